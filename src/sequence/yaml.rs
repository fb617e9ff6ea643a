//! The sequence file and the config file as written (serde types, unknown keys refused).

use crate::scene::FacadeMode;
use crate::scene::yaml::{MaterialSpec, Num, ObjectSpec, OrderedMap, Vec3Spec};
use crate::settings::{Backend, Discontinuity, MeshMode, SlurmConfig, Spp};
use serde::de::{self, Deserializer, Visitor};
use serde::{Deserialize, Serialize};
use serde_saphyr::Spanned;
use std::fmt;

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct SequenceFile {
    /// The sequence's name (used for the output folder's report).
    pub sequence: Spanned<String>,
    /// The set: a scene file, relative to the sequence file.
    pub set: Spanned<String>,
    /// A preset of config/default.yaml (default: its `quality`).
    #[serde(default)]
    pub quality: Option<Spanned<String>>,
    /// Output folder (default ./facade-out in the current folder).
    #[serde(default)]
    pub output: Option<String>,
    /// Cache folder (default .facade-cache beside the sequence file).
    #[serde(default)]
    pub cache: Option<String>,
    /// Shot image size before validation's resolution_scale (default: the preset's).
    #[serde(default)]
    pub resolution: Option<Spanned<[u32; 2]>>,
    /// Samples per pixel of the shots' production frames (default: the preset's).
    #[serde(default)]
    pub spp: Option<Spanned<u32>>,
    #[serde(default)]
    pub facades: Vec<FacadeEntry>,
    pub shots: Vec<ShotSpec>,
    /// Settings to try beside each swept Facade's own (`sweep:`).
    #[serde(default)]
    pub sweep: Option<Spanned<SweepSpec>>,
    /// The frames stage (default: the preset's).
    #[serde(default)]
    pub frames: Option<super::FramesStage>,
    /// Whether automatic Facades get selected settings (default: the preset's).
    #[serde(default)]
    pub select_facades: Option<bool>,
    /// How this sequence runs (default: the config's `run`), key by key.
    #[serde(default)]
    pub run: Option<RunSpec>,
}

/// A sequence's `run:` block: each key given replaces the config's.
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RunSpec {
    #[serde(default)]
    pub backend: Option<Backend>,
    #[serde(default)]
    pub workers: Option<usize>,
    #[serde(default)]
    pub retries: Option<u32>,
    #[serde(default)]
    pub task_timeout_s: Option<Spanned<f64>>,
    #[serde(default)]
    pub slurm: Option<Spanned<SlurmConfig>>,
}

/// A sweep: every combination of the axes' values, for the Facades of `shots`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct SweepSpec {
    /// The shots whose Facades are swept (default: every shot with a Facade).
    #[serde(default)]
    pub shots: Option<Vec<Spanned<String>>>,
    pub axes: Spanned<SweepAxes>,
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct SweepAxes {
    /// Face resolutions.
    #[serde(default)]
    pub resolution: Option<Spanned<Vec<u32>>>,
    /// Capture samples per pixel.
    #[serde(default)]
    pub spp: Option<Spanned<Vec<u32>>>,
    /// `uniform:G` / `adaptive:TOL`.
    #[serde(default)]
    pub mesh: Option<Spanned<Vec<String>>>,
    #[serde(default)]
    pub discontinuity: Option<Spanned<Vec<Discontinuity>>>,
    /// Production samples per pixel the points' costs and noise are projected to.
    #[serde(default)]
    pub render_spp: Option<Spanned<Vec<u32>>>,
}

/// An explicit Facade; unset keys come from the quality preset.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct FacadeEntry {
    pub name: Spanned<String>,
    pub at: Spanned<Vec3Spec>,
    #[serde(default)]
    pub resolution: Option<Spanned<u32>>,
    #[serde(default)]
    pub tiles: Option<Spanned<u32>>,
    #[serde(default)]
    pub spp: Option<Spanned<u32>>,
    #[serde(default)]
    pub mesh: Option<Spanned<String>>,
    #[serde(default)]
    pub discontinuity: Option<Discontinuity>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct ShotSpec {
    pub name: Spanned<String>,
    /// First and last frame, inclusive.
    pub frames: Spanned<[i64; 2]>,
    pub camera: Spanned<ShotCamera>,
    /// Scene fragment (materials and objects) standing in front of the set.
    #[serde(default)]
    pub foreground: Option<Spanned<ForegroundSpec>>,
    /// A Facade's name, `auto` (default) or `none`.
    #[serde(default)]
    pub facade: Option<Spanned<String>>,
    #[serde(default)]
    pub mode: FacadeMode,
    #[serde(default)]
    pub validate: Option<ValidateSpec>,
}

/// A static camera (position, look_at, fov) or keyframes (`keys`) interpolated linearly.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct ShotCamera {
    #[serde(default)]
    pub position: Option<Vec3Spec>,
    #[serde(default)]
    pub look_at: Option<Vec3Spec>,
    #[serde(default)]
    pub fov: Option<Num>,
    /// Default +Y.
    #[serde(default)]
    pub up: Option<Vec3Spec>,
    /// Present (even empty, `keys:` with nothing after it) or not: an empty one is an
    /// error at its own place.
    #[serde(default, deserialize_with = "present")]
    pub keys: Option<Spanned<Option<Vec<Spanned<CameraKey>>>>>,
}

/// A key that is there, whatever its value (serde calls this only for keys present).
fn present<'de, D: Deserializer<'de>, T: Deserialize<'de>>(d: D) -> Result<Option<T>, D::Error> {
    T::deserialize(d).map(Some)
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CameraKey {
    pub frame: i64,
    pub position: Vec3Spec,
    pub look_at: Vec3Spec,
    pub fov: Num,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct ForegroundSpec {
    #[serde(default)]
    pub materials: OrderedMap<MaterialSpec>,
    #[serde(default)]
    pub objects: Vec<ObjectSpec>,
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct ValidateSpec {
    #[serde(default)]
    pub frames: Option<Spanned<Vec<FrameSel>>>,
    #[serde(default)]
    pub resolution_scale: Option<Spanned<Num>>,
    #[serde(default)]
    pub spp: Option<Spanned<u32>>,
    #[serde(default)]
    pub max_spp: Option<Spanned<u32>>,
    #[serde(default)]
    pub error_budget: Option<Spanned<Num>>,
}

/// A validated frame: `first`, `middle`, `last`, or a frame number.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum FrameSel {
    First,
    Middle,
    Last,
    Number(i64),
}

impl<'de> Deserialize<'de> for FrameSel {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl Visitor<'_> for V {
            type Value = FrameSel;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("`first`, `middle`, `last` or a frame number")
            }
            fn visit_str<E: de::Error>(self, s: &str) -> Result<FrameSel, E> {
                match s {
                    "first" => Ok(FrameSel::First),
                    "middle" => Ok(FrameSel::Middle),
                    "last" => Ok(FrameSel::Last),
                    other => Err(E::custom(format!(
                        "expected `first`, `middle`, `last` or a frame number, found `{other}`"
                    ))),
                }
            }
            fn visit_i64<E: de::Error>(self, v: i64) -> Result<FrameSel, E> {
                Ok(FrameSel::Number(v))
            }
            fn visit_u64<E: de::Error>(self, v: u64) -> Result<FrameSel, E> {
                Ok(FrameSel::Number(v as i64))
            }
        }
        d.deserialize_any(V)
    }
}

/// config/default.yaml.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ConfigFile {
    pub quality: String,
    pub presets: std::collections::BTreeMap<String, Preset>,
    pub run: RunConfig,
    pub limits: crate::settings::limits::Limits,
}

/// The file `FACADE_CONFIG` names: what a studio sets over config/default.yaml.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct UserConfig {
    /// Replaces config/default.yaml's `limits:` key by key.
    #[serde(default)]
    pub limits: Option<crate::settings::limits::Limits>,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Preset {
    pub resolution: [u32; 2],
    pub spp: Spp,
    pub frames: super::FramesStage,
    pub facade: FacadeDefaults,
    pub validate: ValidateDefaults,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FacadeDefaults {
    pub resolution: u32,
    pub tiles: u32,
    pub spp: Spp,
    pub mesh: MeshMode,
    pub discontinuity: Discontinuity,
    pub select: bool,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ValidateDefaults {
    pub frames: Vec<FrameSel>,
    pub resolution_scale: f64,
    pub spp: Spp,
    pub max_spp: Spp,
    pub error_budget: f64,
}

#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct RunConfig {
    /// Where tasks run: local, process or slurm.
    pub backend: Backend,
    pub workers: usize,
    pub retries: u32,
    /// A running task attempt longer than this fails (none: no limit).
    #[serde(default)]
    pub task_timeout_s: Option<f64>,
    #[serde(default)]
    pub slurm: SlurmConfig,
    pub parallax_pixels: f64,
    #[serde(default)]
    pub price_per_core_hour: Option<f64>,
}
