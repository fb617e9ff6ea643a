//! OpenEXR reading and writing (through the `exr` crate), with atomic writes.

use crate::atomic::write_atomically;
use exr::prelude::*;
use std::path::Path;

/// Sample storage of one output channel.
pub enum ChannelSamples {
    F32(Vec<f32>),
    /// Stored as half floats; the values are given as f32 and converted on write.
    F16(Vec<f32>),
}

/// One channel of an image to write, row-major, top row first.
pub struct OutChannel {
    pub name: String,
    pub samples: ChannelSamples,
}

/// Where a written image sits: its data window inside the full (display) window, so a
/// tile of an image is a valid EXR that compositing tools place correctly.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Window {
    pub x: u32,
    pub y: u32,
    pub width: u32,
    pub height: u32,
    pub full_width: u32,
    pub full_height: u32,
}

impl Window {
    /// A whole n x n image (a face, or its corner grid).
    pub(crate) fn square(n: u32) -> Window {
        Window {
            x: 0,
            y: 0,
            width: n,
            height: n,
            full_width: n,
            full_height: n,
        }
    }
}

/// Writes the channels as one scanline EXR (ZIP, increasing line order, so the bytes are a
/// function of the pixels only). The file appears complete or not at all.
pub fn write(path: &Path, window: Window, channels: Vec<OutChannel>) -> std::io::Result<()> {
    let size = (window.width as usize, window.height as usize);
    let list: Vec<AnyChannel<FlatSamples>> = channels
        .into_iter()
        .map(|c| {
            let samples = match c.samples {
                ChannelSamples::F32(v) => FlatSamples::F32(v),
                ChannelSamples::F16(v) => {
                    FlatSamples::F16(v.into_iter().map(f16::from_f32).collect())
                }
            };
            AnyChannel::new(c.name.as_str(), samples)
        })
        .collect();
    let attributes = LayerAttributes {
        layer_position: Vec2(window.x as i32, window.y as i32),
        ..Default::default()
    };
    let encoding = Encoding {
        compression: Compression::ZIP16,
        blocks: Blocks::ScanLines,
        line_order: LineOrder::Increasing,
    };
    let layer = Layer::new(
        size,
        attributes,
        encoding,
        AnyChannels::sort(SmallVec::from_vec(list)),
    );
    let mut image = Image::from_layer(layer);
    image.attributes.display_window = IntegerBounds::new(
        (0, 0),
        (window.full_width as usize, window.full_height as usize),
    );
    write_atomically(path, |file| {
        let mut buf = std::io::Cursor::new(Vec::new());
        image.write().to_buffered(&mut buf).map_err(to_io)?;
        std::io::Write::write_all(file, buf.get_ref())
    })
}

/// R, G, B, A and Z, all float32: the layout of captured faces and validation renders.
pub(crate) fn write_rgbaz(
    path: &Path,
    window: Window,
    rgba: &[[f32; 4]],
    z: &[f32],
) -> std::io::Result<()> {
    let ch = |n: &str, k: usize| OutChannel {
        name: n.into(),
        samples: ChannelSamples::F32(rgba.iter().map(|p| p[k]).collect()),
    };
    write(
        path,
        window,
        vec![
            ch("R", 0),
            ch("G", 1),
            ch("B", 2),
            ch("A", 3),
            OutChannel {
                name: "Z".into(),
                samples: ChannelSamples::F32(z.to_vec()),
            },
        ],
    )
}

fn to_io(e: exr::error::Error) -> std::io::Error {
    match e {
        exr::error::Error::Io(e) => e,
        e => std::io::Error::other(e),
    }
}

/// A read image: every channel as f32, row-major, top row first.
pub struct ExrImage {
    pub width: usize,
    pub height: usize,
    /// Data window origin inside the display window.
    pub x: i32,
    pub y: i32,
    pub channels: Vec<(String, Vec<f32>)>,
}

impl ExrImage {
    pub fn channel(&self, name: &str) -> Option<&[f32]> {
        self.channels
            .iter()
            .find(|(n, _)| n == name)
            .map(|(_, v)| v.as_slice())
    }

    /// R, G, B as triples, or an error naming the missing channel.
    pub fn rgb(&self) -> std::result::Result<Vec<[f32; 3]>, String> {
        let get = |n: &str| {
            self.channel(n)
                .ok_or_else(|| format!("the image has no `{n}` channel"))
        };
        let (r, g, b) = (get("R")?, get("G")?, get("B")?);
        Ok((0..self.width * self.height)
            .map(|i| [r[i], g[i], b[i]])
            .collect())
    }
}

/// The most a compression method can expand bytes of a file into bytes of samples (the
/// theoretical bounds, with room to spare): no real file comes near them.
fn max_expansion(c: Compression) -> u64 {
    match c {
        Compression::Uncompressed => 1,
        // A 4x4 block of halves (32 bytes) from 3 bytes at least; floats are stored raw.
        Compression::B44 | Compression::B44A => 11,
        // A repeat run: 2 bytes for 128.
        Compression::RLE => 64,
        // Deflate's limit, then 3 bytes per float for PXR24.
        Compression::ZIP1 | Compression::ZIP16 => 1032,
        Compression::PXR24 => 1376,
        // Huffman run codes: 255 repeats of a 16-bit value in 10 bits or more.
        Compression::PIZ => 4096,
        // Run lengths then deflate (DWA), wavelets (HTJ2K): bounded far below this.
        _ => 1 << 17,
    }
}

/// Reads the first layer of an EXR file, all channels converted to f32.
pub fn read(path: &Path) -> std::result::Result<ExrImage, exr::error::Error> {
    crate::fsread::check_regular(path)?;
    // The header first: an image whose header claims more pixels than this program
    // allocates is refused before its buffers are.
    let meta = exr::meta::MetaData::read_from_file(path, false)?;
    for header in &meta.headers {
        let size = header.layer_size;
        let pixels = (size.0 as u64).saturating_mul(size.1 as u64);
        if pixels > crate::settings::limits::get().image_pixels {
            return Err(exr::error::Error::Invalid(std::borrow::Cow::Owned(
                format!(
                    "the image claims {}x{} pixels; the limit is {} pixels",
                    size.0,
                    size.1,
                    crate::settings::limits::get().image_pixels
                ),
            )));
        }
        // Nor can the file hold more samples than its compression expands its bytes to:
        // a few hundred bytes claiming a 14M-pixel line made the reader touch 1.7 GB
        // before it found the data missing (tests/data/fuzz/exr/).
        let bytes: u64 = header
            .channels
            .list
            .iter()
            .map(|c| {
                let (w, h) = (size.0 / c.sampling.0.max(1), size.1 / c.sampling.1.max(1));
                (w as u64).saturating_mul(h as u64).saturating_mul(
                    if c.sample_type == SampleType::F16 {
                        2
                    } else {
                        4
                    },
                )
            })
            .fold(0, u64::saturating_add);
        let file = std::fs::metadata(path)?.len();
        if bytes > file.saturating_mul(max_expansion(header.compression)) {
            return Err(exr::error::Error::Invalid(std::borrow::Cow::Owned(
                format!(
                    "the image claims {}x{} pixels of {} channels, {bytes} bytes of samples; a {file}-byte file can't hold them ({} compression)",
                    size.0,
                    size.1,
                    header.channels.list.len(),
                    header.compression
                ),
            )));
        }
    }
    let image = read_first_flat_layer_from_file(path)?;
    let layer = image.layer_data;
    let size = layer.size;
    let channels = layer
        .channel_data
        .list
        .into_iter()
        .map(|c| {
            (
                c.name.to_string(),
                c.sample_data.values_as_f32().collect::<Vec<f32>>(),
            )
        })
        .collect();
    Ok(ExrImage {
        width: size.0,
        height: size.1,
        x: layer.attributes.layer_position.0,
        y: layer.attributes.layer_position.1,
        channels,
    })
}
