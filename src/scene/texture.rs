//! Image textures of materials (albedo and opacity), decoded once at load into linear
//! values, and their bilinear lookup in Mitsuba 3's `bitmap` convention.
//!
//! Conventions (checked against Mitsuba 3.9.1): an OBJ texture coordinate (u, v) has v
//! growing upwards, and the image's row 0 is its top, so texel space is
//! x = u W - 1/2, y = (1 - v) H - 1/2; coordinates wrap (Mitsuba's default `repeat`).
//! 8-bit colour is sRGB-encoded and decoded to linear before filtering, as Mitsuba does
//! when it loads a PNG or JPEG; alpha is linear. Only PNG and JPEG are read: what
//! production sets use for albedo and masks (HDR textures would be EXR, not needed yet).

use glam::{Vec2, Vec3};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// What a texture holds.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum Texels {
    /// Linear RGB (an albedo), row-major, row 0 at the top.
    Rgb(Vec<Vec3>),
    /// One linear value per texel in [0, 1] (an opacity), row-major, row 0 at the top.
    Scalar(Vec<f32>),
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Texture {
    /// The image file (for messages).
    pub path: PathBuf,
    pub width: u32,
    pub height: u32,
    pub texels: Texels,
}

/// Why an image could not be used as a texture.
#[derive(Debug, thiserror::Error)]
pub enum TextureError {
    #[error("cannot read it: {0}")]
    Read(#[source] std::io::Error),
    #[error("not a PNG or JPEG image it can decode: {0}")]
    Decode(#[source] image::ImageError),
    /// Over `limits.texture_pixels` (the message says so in the limit's terms).
    #[error("{0}")]
    TooLarge(String),
    #[error(
        "an opacity mask needs an alpha channel or a one-channel (grey) image; this one has {0} colour channels and no alpha"
    )]
    NoOpacity(u8),
}

/// Which values of an image a texture takes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Use {
    /// Its colour, sRGB-decoded.
    Albedo,
    /// Its alpha channel, or the value of a grey image without one, as stored (linear).
    Opacity,
}

/// The sRGB transfer function's inverse (IEC 61966-2-1), as Mitsuba applies it to 8-bit
/// images.
pub(crate) fn srgb_to_linear(c: f32) -> f32 {
    if c <= 0.04045 {
        c / 12.92
    } else {
        ((c + 0.055) / 1.055).powf(2.4)
    }
}

/// Reads `path` as a texture for `usage`. Its size is checked against
/// `limits.texture_pixels` from the header, before the pixels are decoded.
pub(crate) fn load(path: &Path, usage: Use) -> Result<Texture, TextureError> {
    crate::fsread::check_regular(path).map_err(TextureError::Read)?;
    let reader = || -> Result<image::ImageReader<_>, TextureError> {
        image::ImageReader::open(path)
            .map_err(TextureError::Read)?
            .with_guessed_format()
            .map_err(TextureError::Read)
    };
    let (width, height) = reader()?.into_dimensions().map_err(TextureError::Decode)?;
    crate::settings::limits::check_texture(width, height).map_err(TextureError::TooLarge)?;
    let mut decoder = reader()?;
    // The pixel limit above is the user's; this only keeps the decoder from allocating
    // more than that limit allows (4 x f32 per pixel at most, with room for its buffers).
    let mut limits = image::Limits::default();
    limits.max_alloc = Some(
        (width as u64 * height as u64)
            .saturating_mul(32)
            .max(1 << 20),
    );
    decoder.limits(limits);
    let image = decoder.decode().map_err(TextureError::Decode)?;
    let color = image.color();
    let texels = match usage {
        Use::Albedo => Texels::Rgb(
            image
                .to_rgb32f()
                .pixels()
                .map(|p| Vec3::from_array(p.0.map(srgb_to_linear)))
                .collect(),
        ),
        Use::Opacity if color.has_alpha() => {
            Texels::Scalar(image.to_rgba32f().pixels().map(|p| p.0[3]).collect())
        }
        Use::Opacity if color.channel_count() == 1 => {
            Texels::Scalar(image.to_luma32f().pixels().map(|p| p.0[0]).collect())
        }
        Use::Opacity => return Err(TextureError::NoOpacity(color.channel_count())),
    };
    Ok(Texture {
        path: path.to_path_buf(),
        width,
        height,
        texels,
    })
}

impl Texture {
    pub fn pixels(&self) -> usize {
        self.width as usize * self.height as usize
    }

    /// Bytes its texels take.
    pub fn memory_bytes(&self) -> usize {
        match &self.texels {
            Texels::Rgb(t) => t.len() * std::mem::size_of::<Vec3>(),
            Texels::Scalar(t) => t.len() * std::mem::size_of::<f32>(),
        }
    }

    /// The four texels around texture coordinate `uv` and their bilinear weights.
    #[inline]
    fn footprint(&self, uv: Vec2) -> ([usize; 4], [f32; 4]) {
        let (w, h) = (self.width as i64, self.height as i64);
        let x = uv.x * self.width as f32 - 0.5;
        let y = (1.0 - uv.y) * self.height as f32 - 0.5;
        // A non-finite coordinate (never from a checked mesh) reads texel 0, not garbage.
        let (x, y) = if x.is_finite() && y.is_finite() {
            (x, y)
        } else {
            (0.0, 0.0)
        };
        let (x0, y0) = (x.floor(), y.floor());
        let (fx, fy) = (x - x0, y - y0);
        let col = |i: i64| (i.rem_euclid(w)) as usize;
        let row = |i: i64| (i.rem_euclid(h)) as usize * w as usize;
        let (x0, y0) = (x0 as i64, y0 as i64);
        (
            [
                row(y0) + col(x0),
                row(y0) + col(x0 + 1),
                row(y0 + 1) + col(x0),
                row(y0 + 1) + col(x0 + 1),
            ],
            [
                (1.0 - fx) * (1.0 - fy),
                fx * (1.0 - fy),
                (1.0 - fx) * fy,
                fx * fy,
            ],
        )
    }

    /// The bilinearly filtered colour at `uv` (a scalar texture reads as grey).
    #[inline]
    pub fn rgb(&self, uv: Vec2) -> Vec3 {
        let (at, w) = self.footprint(uv);
        match &self.texels {
            Texels::Rgb(t) => t[at[0]] * w[0] + t[at[1]] * w[1] + t[at[2]] * w[2] + t[at[3]] * w[3],
            Texels::Scalar(_) => Vec3::splat(self.value(uv)),
        }
    }

    /// The bilinearly filtered value at `uv` (an RGB texture reads as its luminance).
    #[inline]
    pub fn value(&self, uv: Vec2) -> f32 {
        let (at, w) = self.footprint(uv);
        match &self.texels {
            Texels::Scalar(t) => {
                t[at[0]] * w[0] + t[at[1]] * w[1] + t[at[2]] * w[2] + t[at[3]] * w[3]
            }
            Texels::Rgb(_) => self.rgb(uv).dot(Vec3::new(0.212671, 0.715160, 0.072169)),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scalar(width: u32, height: u32, v: &[f32]) -> Texture {
        Texture {
            path: "t".into(),
            width,
            height,
            texels: Texels::Scalar(v.to_vec()),
        }
    }

    #[test]
    fn srgb_decoding_matches_the_standard() {
        assert_eq!(srgb_to_linear(0.0), 0.0);
        assert!((srgb_to_linear(1.0) - 1.0).abs() < 1e-6);
        // 0.04045 is the knee: both pieces agree there.
        assert!((srgb_to_linear(0.04045) - 0.04045 / 12.92).abs() < 1e-7);
        // 128/255 decodes to 0.21586 (tables of sRGB), 106/255 to 0.14413 (Mitsuba's
        // value for that texel of the living room's leaf.png).
        assert!((srgb_to_linear(128.0 / 255.0) - 0.215861).abs() < 1e-5);
        assert!((srgb_to_linear(106.0 / 255.0) - 0.144128).abs() < 1e-5);
    }

    /// A 2 x 2 texture: texel centres sit at u, v in {1/4, 3/4}; between them the value is
    /// linear, and past the border it wraps.
    #[test]
    fn bilinear_lookup_interpolates_between_texel_centres_and_wraps() {
        // Row 0 (top): 0, 1; row 1 (bottom): 2, 3.
        let t = scalar(2, 2, &[0.0, 1.0, 2.0, 3.0]);
        let at = |u: f32, v: f32| t.value(Vec2::new(u, v));
        // Texel centres: v = 3/4 is the top row.
        assert_eq!(at(0.25, 0.75), 0.0);
        assert_eq!(at(0.75, 0.75), 1.0);
        assert_eq!(at(0.25, 0.25), 2.0);
        assert_eq!(at(0.75, 0.25), 3.0);
        // Half-way between all four.
        assert!((at(0.5, 0.5) - 1.5).abs() < 1e-6);
        // A quarter of the way from the top-left centre to the right one.
        assert!((at(0.375, 0.75) - 0.25).abs() < 1e-6);
        // u = 0 is the left border: half-way between texel 0 and, wrapped, texel 1.
        assert!((at(0.0, 0.75) - 0.5).abs() < 1e-6);
        // Repeat: a whole period further reads the same.
        assert!((at(1.375, -0.25) - at(0.375, 0.75)).abs() < 1e-6);
    }

    #[test]
    fn an_rgb_texture_interpolates_each_channel() {
        let t = Texture {
            path: "t".into(),
            width: 2,
            height: 1,
            texels: Texels::Rgb(vec![Vec3::new(1.0, 0.0, 0.0), Vec3::new(0.0, 0.0, 1.0)]),
        };
        let mid = t.rgb(Vec2::new(0.5, 0.5));
        assert!((mid - Vec3::new(0.5, 0.0, 0.5)).abs().max_element() < 1e-6);
    }

    /// Decoding a real file: sRGB colour to linear, alpha as stored.
    #[test]
    fn png_colour_is_srgb_decoded_and_alpha_kept_linear() {
        let dir = std::env::temp_dir().join(format!("facade-texture-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("t.png");
        let img =
            image::RgbaImage::from_raw(2, 1, vec![128, 0, 255, 128, 255, 255, 255, 0]).unwrap();
        img.save(&path).unwrap();
        let albedo = load(&path, Use::Albedo).unwrap();
        let Texels::Rgb(rgb) = &albedo.texels else {
            panic!("albedo is RGB")
        };
        assert!((rgb[0].x - 0.215861).abs() < 1e-5 && rgb[0].y == 0.0 && rgb[0].z == 1.0);
        let opacity = load(&path, Use::Opacity).unwrap();
        assert_eq!(opacity.texels, Texels::Scalar(vec![128.0 / 255.0, 0.0]));
        // RGB without alpha is no mask.
        image::RgbImage::from_raw(1, 1, vec![1, 2, 3])
            .unwrap()
            .save(&path)
            .unwrap();
        assert!(matches!(
            load(&path, Use::Opacity),
            Err(TextureError::NoOpacity(3))
        ));
        std::fs::write(&path, b"not an image").unwrap();
        assert!(matches!(
            load(&path, Use::Albedo),
            Err(TextureError::Decode(_))
        ));
        let _ = std::fs::remove_dir_all(&dir);
    }
}
