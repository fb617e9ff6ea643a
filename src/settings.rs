//! The settings a user chooses, one type per concept, checked once where they are parsed
//! (a flag, a sequence key, a task's parameters) and trusted everywhere after.
//!
//! Nothing here knows how a setting was written: a failed check is a [`SettingError`]
//! naming the [`Setting`], and the caller says where it came from (`cli` names the flag,
//! the sequence loader points at the YAML key).

use glam::DVec3;
use serde::{Deserialize, Deserializer, Serialize, Serializer};
use std::fmt;
use std::num::NonZeroU32;

/// Limits checked where input is parsed, before anything is allocated or written: a size
/// that can't be allocated is a clear error naming its place, never an abort halfway
/// through a run. The defaults are sized for this project's machines (24 GiB) and live in
/// config/default.yaml (`limits:`); a studio that needs more raises them in the file that
/// `FACADE_CONFIG` names (docs/limits.md). The command line installs them once at start
/// ([`limits::install`]); code that runs without it (tests, examples) gets the defaults.
pub mod limits {
    use serde::{Deserialize, Serialize};

    #[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
    #[serde(deny_unknown_fields, default)]
    pub struct Limits {
        /// Pixels of one image (width x height): 2^28, a 16384 x 16384 frame, whose RGBA
        /// and Z buffers take 5 GiB. Renders, validation frames and environment maps.
        pub image_pixels: u64,
        /// Pixels of one texture (width x height), checked from the image's header before
        /// it is decoded: 2^26, an 8192 x 8192 map, takes 768 MiB as linear RGB f32.
        pub texture_pixels: u64,
        /// Pixels per side of a Facade face: six 8192^2 faces (RGBA + Z + corners) take
        /// 8 GiB.
        pub face_resolution: u32,
        /// Samples per pixel.
        pub spp: u32,
        /// Triangles of one scene (a set, a foreground): 10^8 take about 12 GiB with
        /// their BVH.
        pub triangles: u64,
        /// Bytes of a name (sequence, shot, Facade): names become parts of file names.
        pub name_bytes: usize,
        /// Bytes of a YAML file (scene, sequence).
        pub yaml_bytes: u64,
        /// YAML nodes (scalars, sequences, mappings) in one file.
        pub yaml_nodes: usize,
        /// Nesting depth of YAML collections.
        pub yaml_depth: usize,
        /// Points of a sweep (combinations of its axes).
        pub sweep_points: usize,
    }

    impl Default for Limits {
        fn default() -> Self {
            Limits {
                image_pixels: 1 << 28,
                texture_pixels: 1 << 26,
                face_resolution: 8192,
                spp: 1 << 20,
                triangles: 100_000_000,
                name_bytes: 200,
                yaml_bytes: 256 << 20,
                yaml_nodes: 20_000_000,
                yaml_depth: 64,
                sweep_points: 256,
            }
        }
    }

    static INSTALLED: std::sync::OnceLock<Limits> = std::sync::OnceLock::new();

    /// Sets the limits of this process (once; later calls change nothing and return
    /// false).
    pub fn install(limits: Limits) -> bool {
        INSTALLED.set(limits).is_ok()
    }

    /// The limits in force.
    pub fn get() -> &'static Limits {
        INSTALLED.get_or_init(Limits::default)
    }

    /// How YAML files are parsed: serde-saphyr's budget set from these limits.
    pub fn yaml_options() -> serde_saphyr::Options {
        yaml_options_for(get())
    }

    /// As [`yaml_options`], for limits not (yet) installed.
    pub fn yaml_options_for(l: &Limits) -> serde_saphyr::Options {
        let mut budget = serde_saphyr::Budget::default();
        budget.max_nodes = l.yaml_nodes;
        budget.max_events = l.yaml_nodes.saturating_mul(4);
        budget.max_depth = l.yaml_depth;
        budget.max_total_scalar_bytes = usize::try_from(l.yaml_bytes).unwrap_or(usize::MAX);
        let mut options = serde_saphyr::Options::default();
        options.budget = Some(budget);
        options
    }

    /// Checks an image size against `image_pixels`.
    pub fn check_image(width: u32, height: u32) -> Result<(), String> {
        check_pixels(width, height, get().image_pixels, "image_pixels")
    }

    /// Checks a texture's size against `texture_pixels`.
    pub fn check_texture(width: u32, height: u32) -> Result<(), String> {
        check_pixels(width, height, get().texture_pixels, "texture_pixels")
    }

    fn check_pixels(width: u32, height: u32, max: u64, limit: &str) -> Result<(), String> {
        let pixels = width as u64 * height as u64;
        if pixels > max {
            Err(format!(
                "{width}x{height} is {pixels} pixels; the limit is {max} (limits.{limit})"
            ))
        } else {
            Ok(())
        }
    }
}

/// Samples per pixel: at least one, by construction.
pub type Spp = NonZeroU32;

/// Which setting a check refers to.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Setting {
    CapturePoint,
    Resolution,
    Tiles,
    Spp,
    MaxDepth,
    Mesh,
    SkyDistance,
}

impl Setting {
    /// The name a person reads in a message ("face resolution").
    pub(crate) fn describe(self) -> &'static str {
        match self {
            Setting::CapturePoint => "capture point",
            Setting::Resolution => "face resolution",
            Setting::Tiles => "tiles per face side",
            Setting::Spp => "samples per pixel",
            Setting::MaxDepth => "max depth",
            Setting::Mesh => "mesh",
            Setting::SkyDistance => "sky distance",
        }
    }
}

/// A setting's value is not allowed; `message` says what was expected and what was found.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{message}")]
pub struct SettingError {
    pub setting: Setting,
    pub message: String,
}

impl SettingError {
    pub(crate) fn new(setting: Setting, message: impl Into<String>) -> Self {
        SettingError {
            setting,
            message: message.into(),
        }
    }
}

/// Path length with Mitsuba's meaning of `max_depth`: the number of path segments, so 1
/// shows emitters only and 2 adds direct light. Written -1 for unbounded (as Mitsuba).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum MaxDepth {
    #[default]
    Unbounded,
    Segments(NonZeroU32),
}

impl MaxDepth {
    /// From Mitsuba's integer: -1 or at least 1.
    pub fn from_mitsuba(d: i64) -> Result<MaxDepth, SettingError> {
        match d {
            -1 => Ok(MaxDepth::Unbounded),
            d if d >= 1 && d <= u32::MAX as i64 => Ok(MaxDepth::Segments(
                NonZeroU32::new(d as u32).expect("d >= 1"),
            )),
            d => Err(SettingError::new(
                Setting::MaxDepth,
                format!("expected -1 (unbounded) or at least 1, found {d}"),
            )),
        }
    }

    /// Mitsuba's integer: -1 for unbounded.
    pub(crate) fn to_mitsuba(self) -> i64 {
        match self {
            MaxDepth::Unbounded => -1,
            MaxDepth::Segments(n) => n.get() as i64,
        }
    }
}

impl fmt::Display for MaxDepth {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.to_mitsuba())
    }
}

impl std::str::FromStr for MaxDepth {
    type Err = SettingError;
    fn from_str(s: &str) -> Result<Self, SettingError> {
        let d: i64 = s.trim().parse().map_err(|_| {
            SettingError::new(
                Setting::MaxDepth,
                format!("expected -1 (unbounded) or at least 1, found `{s}`"),
            )
        })?;
        MaxDepth::from_mitsuba(d)
    }
}

impl Serialize for MaxDepth {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_i64(self.to_mitsuba())
    }
}

impl<'de> Deserialize<'de> for MaxDepth {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        MaxDepth::from_mitsuba(i64::deserialize(d)?).map_err(serde::de::Error::custom)
    }
}

/// How a face is meshed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum MeshMode {
    /// G x G cells per face side (the production method).
    Uniform { grid: u32 },
    /// A quadtree refined where the mesh misses the captured depth by more than this
    /// relative tolerance.
    Adaptive { tolerance: f64 },
}

impl std::str::FromStr for MeshMode {
    type Err = SettingError;
    fn from_str(s: &str) -> Result<Self, SettingError> {
        let bad = || {
            SettingError::new(
                Setting::Mesh,
                format!(
                    "expected `uniform:G` (G cells per face side) or `adaptive:TOL` (relative depth tolerance, e.g. 0.01), found `{s}`"
                ),
            )
        };
        match s.split_once(':') {
            Some(("uniform", g)) => g
                .parse::<u32>()
                .ok()
                .filter(|g| *g > 0)
                .map(|grid| MeshMode::Uniform { grid })
                .ok_or_else(bad),
            Some(("adaptive", t)) => t
                .parse::<f64>()
                .ok()
                .filter(|t| t.is_finite() && *t > 0.0)
                .map(|tolerance| MeshMode::Adaptive { tolerance })
                .ok_or_else(bad),
            _ => Err(bad()),
        }
    }
}

impl fmt::Display for MeshMode {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            MeshMode::Uniform { grid } => write!(f, "uniform:{grid}"),
            MeshMode::Adaptive { tolerance } => write!(f, "adaptive:{tolerance}"),
        }
    }
}

// Written as in a sequence file (`uniform:32`), so manifests and task specs read back.
impl Serialize for MeshMode {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.collect_str(self)
    }
}

impl<'de> Deserialize<'de> for MeshMode {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        String::deserialize(d)?
            .parse()
            .map_err(serde::de::Error::custom)
    }
}

/// What meshing does with a triangle that spans a depth jump.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "snake_case")]
pub enum Discontinuity {
    /// Keep it: a stretched rubber sheet.
    Keep,
    /// Remove it: a hole.
    Cut,
}

impl fmt::Display for Discontinuity {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Discontinuity::Keep => "keep",
            Discontinuity::Cut => "cut",
        })
    }
}

/// What a capture renders: shared by every tile of one Facade.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CaptureSettings {
    /// The capture point (world units).
    #[serde(with = "dvec3")]
    pub at: DVec3,
    /// Pixels per face side.
    pub resolution: u32,
    /// Tiles per face side (each face is T x T tiles, the unit of farm work).
    pub tiles: u32,
    pub spp: Spp,
    pub seed: u64,
    pub max_depth: MaxDepth,
}

impl CaptureSettings {
    pub(crate) fn check(&self) -> Result<(), SettingError> {
        if !self.at.is_finite() {
            return Err(SettingError::new(
                Setting::CapturePoint,
                format!("expected a finite capture point, found {}", self.at),
            ));
        }
        if self.resolution == 0 || self.resolution > limits::get().face_resolution {
            return Err(SettingError::new(
                Setting::Resolution,
                format!(
                    "expected a face resolution of 1 to {} pixels, found {}",
                    limits::get().face_resolution,
                    self.resolution
                ),
            ));
        }
        if self.spp.get() > limits::get().spp {
            return Err(SettingError::new(
                Setting::Spp,
                format!(
                    "expected at most {} samples per pixel, found {}",
                    limits::get().spp,
                    self.spp
                ),
            ));
        }
        if self.tiles == 0 || self.tiles > self.resolution {
            return Err(SettingError::new(
                Setting::Tiles,
                format!(
                    "expected 1 to {} tiles per face side (the face resolution), found {}",
                    self.resolution, self.tiles
                ),
            ));
        }
        Ok(())
    }
}

/// How each captured face becomes a mesh.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct MeshSettings {
    pub mode: MeshMode,
    pub discontinuity: Discontinuity,
    /// Where sky vertices go; `None`: ten times the farthest captured depth.
    #[serde(default)]
    pub sky_distance: Option<f64>,
}

impl MeshSettings {
    /// Checks the mode against the face resolution it will mesh, and the sky distance.
    pub(crate) fn check(&self, resolution: u32) -> Result<(), SettingError> {
        if let Some(d) = self.sky_distance {
            check_sky_distance(d)?;
        }
        match self.mode {
            MeshMode::Uniform { grid } if grid == 0 || !resolution.is_multiple_of(grid) => {
                Err(SettingError::new(
                    Setting::Mesh,
                    format!(
                        "uniform:{grid} needs a grid that divides the face resolution {resolution} (vertices sit on pixel corners)"
                    ),
                ))
            }
            MeshMode::Adaptive { .. } if !resolution.is_power_of_two() => Err(SettingError::new(
                Setting::Resolution,
                format!(
                    "adaptive meshing needs a power-of-two face resolution (found {resolution}) so that quadtree cells halve exactly"
                ),
            )),
            _ => Ok(()),
        }
    }
}

/// Everything that decides a Facade's content: how it is captured and how it is meshed.
/// The planner, `facade bake` and the asset's manifest all hold this one value.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct FacadeSettings {
    pub capture: CaptureSettings,
    pub mesh: MeshSettings,
}

impl FacadeSettings {
    /// These settings at another face resolution, with as many tiles as keep a tile's
    /// size (at least one, at most as many as before): tiles split the work, not the
    /// content (a tile's pixels are those of the whole face), so a coarser capture needs
    /// fewer tasks.
    pub(crate) fn with_resolution(&self, resolution: u32) -> FacadeSettings {
        let mut s = *self;
        let per_tile = self
            .capture
            .resolution
            .div_ceil(self.capture.tiles.max(1))
            .max(1);
        s.capture.resolution = resolution;
        // Never more tiles than the settings had: a finer capture keeps their tiles.
        s.capture.tiles = resolution
            .div_ceil(per_tile)
            .clamp(1, self.capture.tiles.max(1));
        s
    }

    pub(crate) fn check(&self) -> Result<(), SettingError> {
        self.capture.check()?;
        self.mesh.check(self.capture.resolution)
    }
}

/// How far a measurement render goes: rounds of samples until the noise of its mean
/// image (relMSE over the measured pixels, estimated from two independent halves) is at
/// most `noise_target`, starting at `first_spp` and never past `max_spp`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Convergence {
    pub first_spp: Spp,
    pub max_spp: Spp,
    pub noise_target: f64,
}

/// Each validation render (reference and Facade) is rendered until its own noise is at
/// most this fraction of the shot's error budget: the two together then leave the bias's
/// interval narrow beside the budget (their sum is a fifth of it, under the quarter a
/// verdict needs).
pub const NOISE_FRACTION_OF_BUDGET: f64 = 0.1;

/// A shot's own render settings, what production frames are rendered at: the size of
/// its images and its samples per pixel.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Production {
    pub width: u32,
    pub height: u32,
    pub spp: Spp,
}

impl Production {
    pub(crate) fn pixels(&self) -> u64 {
        self.width as u64 * self.height as u64
    }
}

/// Samples per pixel from a count that may be zero.
pub(crate) fn check_spp(n: u32) -> Result<Spp, SettingError> {
    match Spp::new(n) {
        Some(spp) if n <= limits::get().spp => Ok(spp),
        _ => Err(SettingError::new(
            Setting::Spp,
            format!(
                "expected 1 to {} samples per pixel, found {n}",
                limits::get().spp
            ),
        )),
    }
}

/// Checks an explicit sky distance (where sky vertices go).
pub(crate) fn check_sky_distance(d: f64) -> Result<f64, SettingError> {
    if d.is_finite() && d > 0.0 {
        Ok(d)
    } else {
        Err(SettingError::new(
            Setting::SkyDistance,
            format!("expected a finite positive distance, found {d}"),
        ))
    }
}

/// `DVec3` as `[x, y, z]` in manifests and task parameters.
mod dvec3 {
    use glam::DVec3;
    use serde::{Deserialize, Deserializer, Serialize, Serializer};

    pub(crate) fn serialize<S: Serializer>(v: &DVec3, s: S) -> Result<S::Ok, S::Error> {
        v.to_array().serialize(s)
    }

    pub(crate) fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<DVec3, D::Error> {
        Ok(DVec3::from_array(<[f64; 3]>::deserialize(d)?))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn max_depth_reads_mitsubas_integers_and_nothing_else() {
        assert_eq!(MaxDepth::from_mitsuba(-1), Ok(MaxDepth::Unbounded));
        assert_eq!(MaxDepth::from_mitsuba(2).unwrap().to_mitsuba(), 2);
        for bad in [0, -2, i64::MIN, u32::MAX as i64 + 1] {
            assert_eq!(
                MaxDepth::from_mitsuba(bad).unwrap_err().setting,
                Setting::MaxDepth
            );
        }
        let two = MaxDepth::from_mitsuba(2).unwrap();
        let json = serde_json::to_string(&two).unwrap();
        assert_eq!(json, "2");
        assert_eq!(
            serde_json::from_str::<MaxDepth>("-1").unwrap(),
            MaxDepth::Unbounded
        );
        assert!(serde_json::from_str::<MaxDepth>("0").is_err());
    }

    #[test]
    fn mesh_modes_round_trip_through_their_written_form() {
        for s in ["uniform:32", "adaptive:0.01"] {
            let m: MeshMode = s.parse().unwrap();
            assert_eq!(m.to_string(), s);
            let json = serde_json::to_string(&m).unwrap();
            assert_eq!(serde_json::from_str::<MeshMode>(&json).unwrap(), m);
        }
        for bad in ["uniform:0", "adaptive:-1", "adaptive:nan", "grid:4", ""] {
            assert!(bad.parse::<MeshMode>().is_err(), "{bad}");
        }
    }

    #[test]
    fn facade_settings_name_the_setting_that_is_wrong() {
        let ok = FacadeSettings {
            capture: CaptureSettings {
                at: DVec3::ZERO,
                resolution: 24,
                tiles: 2,
                spp: Spp::new(4).unwrap(),
                seed: 0,
                max_depth: MaxDepth::Unbounded,
            },
            mesh: MeshSettings {
                mode: MeshMode::Uniform { grid: 8 },
                discontinuity: Discontinuity::Keep,
                sky_distance: None,
            },
        };
        assert_eq!(ok.check(), Ok(()));
        let mut adaptive = ok;
        adaptive.mesh.mode = MeshMode::Adaptive { tolerance: 0.01 };
        assert_eq!(adaptive.check().unwrap_err().setting, Setting::Resolution);
        let mut tiles = ok;
        tiles.capture.tiles = 25;
        assert_eq!(tiles.check().unwrap_err().setting, Setting::Tiles);
        let mut grid = ok;
        grid.mesh.mode = MeshMode::Uniform { grid: 7 };
        assert_eq!(grid.check().unwrap_err().setting, Setting::Mesh);
        let mut at = ok;
        at.capture.at = DVec3::new(f64::NAN, 0.0, 0.0);
        assert_eq!(at.check().unwrap_err().setting, Setting::CapturePoint);
    }
}

/// Where a run's tasks run (`run.backend`, `--backend`).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "snake_case")]
pub enum Backend {
    /// Worker threads in the driver's process.
    #[default]
    Local,
    /// Each task a `facade task run` child process.
    Process,
    /// Each task (or a few small ones) a Slurm job.
    Slurm,
}

impl std::fmt::Display for Backend {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Backend::Local => "local",
            Backend::Process => "process",
            Backend::Slurm => "slurm",
        })
    }
}

/// `run.slurm` in the config or a sequence's `run:` block.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SlurmConfig {
    /// `--partition` (default: the cluster's default partition).
    pub partition: Option<String>,
    /// `--account`.
    pub account: Option<String>,
    /// `--time` per job, in Slurm's syntax (`30`, `1:00:00`, `1-0`).
    pub time_limit: Option<String>,
    /// `--cpus-per-task`; also the threads each task renders with.
    pub cpus_per_task: u32,
    /// More sbatch options, each one argument (`--qos=high`, `--exclude=node7`).
    pub extra_args: Vec<String>,
    /// Jobs in the queue at once (pending or running), at most.
    pub max_jobs: usize,
    /// Tasks of one kind that go in one job (Slurm's per-job overhead is ~1 s).
    pub tasks_per_job: usize,
    /// Seconds between two `squeue` calls.
    pub poll_seconds: f64,
}

impl Default for SlurmConfig {
    fn default() -> Self {
        SlurmConfig {
            partition: None,
            account: None,
            time_limit: None,
            cpus_per_task: 1,
            extra_args: Vec::new(),
            max_jobs: 200,
            tasks_per_job: 1,
            poll_seconds: 0.5,
        }
    }
}
