//! The scene file as written: serde types that mirror the YAML one to one.
//!
//! Every struct denies unknown keys (so a typo is an error listing the valid keys), and no
//! enum is untagged (serde's untagged errors say nothing useful). Values that are checked
//! after parsing keep their source position in a [`Spanned`], so those checks can point
//! at the line and column too. [`super::load`] turns these into the resolved [`super::Scene`].

use serde::Deserialize;
use serde::de::{self, Deserializer, MapAccess, SeqAccess, Visitor};
use serde_saphyr::Spanned;
use std::fmt;

/// A finite number. NaN and infinities are rejected where they are written.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Num(pub f64);

impl<'de> Deserialize<'de> for Num {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let v = f64::deserialize(d)?;
        if v.is_finite() {
            Ok(Num(v))
        } else {
            Err(de::Error::custom(format!(
                "expected a finite number, found {v}"
            )))
        }
    }
}

/// Three finite numbers, `[x, y, z]`.
pub(crate) type Vec3Spec = [Num; 3];

/// A linear Rec.709 RGB triple: finite and non-negative.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Rgb(pub [f64; 3]);

impl<'de> Deserialize<'de> for Rgb {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let v = <[Num; 3]>::deserialize(d)?;
        let rgb = [v[0].0, v[1].0, v[2].0];
        if rgb.iter().any(|c| *c < 0.0) {
            return Err(de::Error::custom(format!(
                "expected a non-negative RGB triple, found [{}, {}, {}]",
                rgb[0], rgb[1], rgb[2]
            )));
        }
        // The renderer computes in f32: a value beyond its range would become infinite.
        if rgb.iter().any(|c| *c > f32::MAX as f64) {
            return Err(de::Error::custom(format!(
                "expected an RGB triple within single precision (at most {:e}), found [{}, {}, {}]",
                f32::MAX,
                rgb[0],
                rgb[1],
                rgb[2]
            )));
        }
        Ok(Rgb(rgb))
    }
}

/// A mapping whose entries keep the order they were written in (the first camera is the
/// default one). Duplicate keys are already rejected by the YAML reader.
#[derive(Debug)]
pub(crate) struct OrderedMap<V>(pub Vec<(Spanned<String>, V)>);

impl<V> Default for OrderedMap<V> {
    fn default() -> Self {
        OrderedMap(Vec::new())
    }
}

impl<'de, V: Deserialize<'de>> Deserialize<'de> for OrderedMap<V> {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V_<V>(std::marker::PhantomData<V>);
        impl<'de, V: Deserialize<'de>> Visitor<'de> for V_<V> {
            type Value = OrderedMap<V>;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("a mapping of names to entries")
            }
            fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<Self::Value, A::Error> {
                let mut out = Vec::new();
                while let Some((k, v)) = map.next_entry::<Spanned<String>, V>()? {
                    out.push((k, v));
                }
                Ok(OrderedMap(out))
            }
        }
        d.deserialize_map(V_(std::marker::PhantomData))
    }
}

/// The whole scene file.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct SceneFile {
    #[serde(default)]
    pub materials: OrderedMap<MaterialSpec>,
    #[serde(default)]
    pub objects: Vec<ObjectSpec>,
    #[serde(default)]
    pub cameras: OrderedMap<CameraSpec>,
    #[serde(default)]
    pub environment: Option<Spanned<EnvironmentSpec>>,
    #[serde(default)]
    pub sun: Option<Spanned<SunSpec>>,
    /// A baked Facade standing in for (or lighting instead of) the set.
    #[serde(default)]
    pub facade: Option<Spanned<FacadeSpec>>,
    /// How next-event estimation picks an emissive triangle: `power` (default) or `tree`.
    #[serde(default)]
    pub light_sampler: super::LightSampler,
}

#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Deserialize, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum FacadeMode {
    /// The Facade lights the scene but camera rays pass through it (alpha 0 behind).
    #[default]
    Lighting,
    /// Camera rays see it too: it replaces the set.
    Visible,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct FacadeSpec {
    /// The asset directory written by `facade bake`, relative to the scene file.
    pub asset: Spanned<String>,
    #[serde(default)]
    pub mode: FacadeMode,
}

/// A Lambertian material, optionally textured and masked.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct MaterialSpec {
    /// Albedo (diffuse reflectance), each channel in [0, 1]. Exactly one of `diffuse`
    /// and `texture`.
    #[serde(default)]
    pub diffuse: Option<Spanned<Rgb>>,
    /// Albedo from an image (PNG or JPEG, sRGB), looked up at the mesh's texture
    /// coordinates; relative to the scene file.
    #[serde(default)]
    pub texture: Option<Spanned<String>>,
    /// Opacity from an image's alpha channel (or a grey image's value): the surface is
    /// met with that probability, else passed through (Mitsuba's `mask`).
    #[serde(default)]
    pub mask: Option<Spanned<String>>,
    /// Reflect on both sides. Default: only the front side reflects, as in Mitsuba.
    #[serde(default)]
    pub two_sided: bool,
}

/// Which normal shading uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub(crate) enum NormalsSpec {
    /// The OBJ's vertex normals, interpolated (the triangle's own where the file has none).
    Vertex,
    /// The triangle's own normal (Mitsuba's `face_normals: true`).
    Face,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub(crate) enum ShapeKind {
    /// The square [-1,1]^2 at z = 0, normal +Z (Mitsuba's `rectangle`).
    Rectangle,
    /// The cube [-1,1]^3, normals outwards (Mitsuba's `cube`).
    Cube,
    /// The unit sphere as a subdivided icosahedron, normals outwards.
    Sphere,
    /// A Wavefront OBJ file (`file:`), relative to the scene file.
    Obj,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct ObjectSpec {
    #[serde(default)]
    pub name: Option<String>,
    pub shape: Spanned<ShapeKind>,
    /// Path of the OBJ file, for `shape: obj`.
    #[serde(default)]
    pub file: Option<Spanned<String>>,
    /// Icosahedron subdivision level, for `shape: sphere` (default 4: 5120 triangles).
    #[serde(default)]
    pub subdivisions: Option<Spanned<u32>>,
    /// Name of an entry of `materials`. Optional for pure emitters (they then reflect nothing).
    #[serde(default)]
    pub material: Option<Spanned<String>>,
    /// Radiance emitted from the front side: makes the object an area light.
    #[serde(default)]
    pub emission: Option<Spanned<Rgb>>,
    /// Turn the object inside out (front side becomes back side), as Mitsuba's `flip_normals`.
    #[serde(default)]
    pub flip_normals: bool,
    /// For `shape: obj`: shade with the file's vertex normals (default, as Mitsuba) or
    /// with the flat triangle normal.
    #[serde(default)]
    pub normals: Option<Spanned<NormalsSpec>>,
    #[serde(default)]
    pub transform: Option<Spanned<TransformSpec>>,
}

/// `scale, then rotate, then translate`, or one 4x4 `matrix`.
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct TransformSpec {
    #[serde(default)]
    pub scale: Option<Spanned<ScaleSpec>>,
    #[serde(default)]
    pub rotate: Option<RotateSpec>,
    #[serde(default)]
    pub translate: Option<Vec3Spec>,
    /// Row-major 4x4 (or 3x4, the last row taken as 0 0 0 1), translation in the last column.
    #[serde(default)]
    pub matrix: Option<Spanned<MatrixSpec>>,
}

/// A uniform scale (one number) or one per axis (`[x, y, z]`).
#[derive(Debug, Clone, Copy)]
pub(crate) struct ScaleSpec(pub [f64; 3]);

impl<'de> Deserialize<'de> for ScaleSpec {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = ScaleSpec;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("a number or a list of three numbers")
            }
            fn visit_f64<E: de::Error>(self, v: f64) -> Result<ScaleSpec, E> {
                if v.is_finite() {
                    Ok(ScaleSpec([v; 3]))
                } else {
                    Err(E::custom(format!("expected a finite number, found {v}")))
                }
            }
            fn visit_i64<E: de::Error>(self, v: i64) -> Result<ScaleSpec, E> {
                Ok(ScaleSpec([v as f64; 3]))
            }
            fn visit_u64<E: de::Error>(self, v: u64) -> Result<ScaleSpec, E> {
                Ok(ScaleSpec([v as f64; 3]))
            }
            fn visit_seq<A: SeqAccess<'de>>(self, seq: A) -> Result<ScaleSpec, A::Error> {
                let v = <[Num; 3]>::deserialize(de::value::SeqAccessDeserializer::new(seq))?;
                Ok(ScaleSpec([v[0].0, v[1].0, v[2].0]))
            }
        }
        d.deserialize_any(V)
    }
}

/// One rotation `{axis: [x, y, z], degrees: a}` or a list of them, applied in order.
#[derive(Debug, Default)]
pub(crate) struct RotateSpec(pub Vec<RotationSpec>);

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RotationSpec {
    pub axis: Spanned<Vec3Spec>,
    pub degrees: Num,
}

impl<'de> Deserialize<'de> for RotateSpec {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = RotateSpec;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("a rotation {axis: [x, y, z], degrees: a} or a list of rotations")
            }
            fn visit_map<A: MapAccess<'de>>(self, map: A) -> Result<RotateSpec, A::Error> {
                let r = RotationSpec::deserialize(de::value::MapAccessDeserializer::new(map))?;
                Ok(RotateSpec(vec![r]))
            }
            fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<RotateSpec, A::Error> {
                let mut out = Vec::new();
                while let Some(r) = seq.next_element::<RotationSpec>()? {
                    out.push(r);
                }
                Ok(RotateSpec(out))
            }
        }
        d.deserialize_any(V)
    }
}

/// Rows of a 4x4 (or 3x4) matrix.
#[derive(Debug, Clone, Deserialize)]
#[serde(transparent)]
pub(crate) struct MatrixSpec(pub Vec<Vec<Num>>);

#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Deserialize, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum FovAxis {
    /// The field of view spans the image width (Mitsuba's default).
    #[default]
    X,
    /// The field of view spans the image height.
    Y,
    /// Whichever of width and height is smaller.
    Smaller,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct CameraSpec {
    #[serde(default)]
    pub position: Option<Spanned<Vec3Spec>>,
    #[serde(default)]
    pub look_at: Option<Spanned<Vec3Spec>>,
    /// Default +Y.
    #[serde(default)]
    pub up: Option<Spanned<Vec3Spec>>,
    /// Mitsuba's camera matrix: columns left, up, forward, position. Replaces
    /// position/look_at/up.
    #[serde(default)]
    pub to_world: Option<Spanned<MatrixSpec>>,
    /// Field of view in degrees, along `fov_axis`.
    pub fov: Spanned<Num>,
    #[serde(default)]
    pub fov_axis: FovAxis,
    /// `[width, height]` in pixels.
    pub resolution: Spanned<[u32; 2]>,
    /// Near clip distance along the view axis (default 0.01, as Mitsuba).
    #[serde(default)]
    pub near: Option<Spanned<Num>>,
    /// Far clip distance along the view axis (default 1e4, as Mitsuba).
    #[serde(default)]
    pub far: Option<Spanned<Num>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct EnvironmentSpec {
    /// A uniform environment of this radiance.
    #[serde(default)]
    pub constant: Option<Rgb>,
    /// An equirectangular (lat-long) OpenEXR map, relative to the scene file.
    #[serde(default)]
    pub map: Option<Spanned<String>>,
    /// Multiplies the radiance (default 1).
    #[serde(default)]
    pub scale: Option<Spanned<Num>>,
    /// Rotation of the map (Mitsuba's `to_world`): only its rotation part is meaningful.
    #[serde(default)]
    pub transform: Option<Spanned<TransformSpec>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct SunSpec {
    /// Direction towards the sun (need not be normalised).
    pub direction: Spanned<Vec3Spec>,
    /// Radiance of the sun's disk.
    #[serde(default)]
    pub radiance: Option<Rgb>,
    /// Irradiance on a surface facing the sun (the radiance is derived from it).
    #[serde(default)]
    pub irradiance: Option<Rgb>,
    /// Apparent diameter in degrees (default 0.53, the real sun).
    #[serde(default)]
    pub angular_diameter: Option<Spanned<Num>>,
}
