//! Sequences: what a coordinator submits (a set, Facades, shots, quality), resolved with
//! the layered config (config/default.yaml, embedded <- the sequence <- CLI flags) into
//! plain values the planner expands. Loading is the only I/O here.

pub mod load;
pub(crate) mod yaml;

pub use load::{Overrides, load_file, load_str};

use crate::error::{Culprit, InputError, IoError};
use crate::hash::ContentHash;
use crate::scene::{FacadeMode, Scene};
use crate::settings::{
    Convergence, FacadeSettings, NOISE_FRACTION_OF_BUDGET, Production, SettingError, Spp,
};
use glam::DVec3;
use std::path::PathBuf;
use std::sync::Arc;
pub(crate) use yaml::RunConfig;

/// The seed every orchestrated capture renders with (part of its settings, so of its key).
pub(crate) const CAPTURE_SEED: u64 = 0x0fac_ade5;

/// config/default.yaml, compiled in.
pub(crate) const DEFAULT_CONFIG: &str = include_str!("../../config/default.yaml");

/// Why a sequence could not be loaded.
#[derive(Debug, thiserror::Error)]
pub enum LoadError {
    /// The sequence is wrong at a place in its file.
    #[error(transparent)]
    Input(#[from] InputError),
    /// The sequence file itself could not be read.
    #[error(transparent)]
    Read(IoError),
    /// The set, or a shot's foreground, is not a scene that loads.
    #[error(transparent)]
    Scene(#[from] crate::scene::LoadError),
    /// The quality asked for from outside the file (an override) names no preset; a
    /// `quality:` written in the file is an [`LoadError::Input`] at its line.
    #[error(
        "unknown quality preset `{name}`; config/default.yaml has: {}",
        known.join(", ")
    )]
    UnknownQuality { name: String, known: Vec<String> },
    /// A preset of the embedded config/default.yaml fails its check (a bug of the build).
    #[error("config/default.yaml, preset `{quality}`: {}: {source}", source.setting.describe())]
    Preset {
        quality: String,
        #[source]
        source: SettingError,
    },
}

impl LoadError {
    /// A YAML file that could not be read, or read as text.
    pub(crate) fn from_yaml_read(e: crate::fsread::YamlReadError, path: &std::path::Path) -> Self {
        match e {
            crate::fsread::YamlReadError::Io(e) => {
                LoadError::Read(IoError::new(crate::error::IoOp::Read, path, e))
            }
            crate::fsread::YamlReadError::NotUtf8(e) => LoadError::Input(e),
        }
    }

    /// The input error inside, if any (its excerpt is printed under the message).
    pub(crate) fn input_error(&self) -> Option<&InputError> {
        match self {
            LoadError::Input(e) => Some(e),
            LoadError::Scene(e) => e.input_error(),
            _ => None,
        }
    }
}

impl LoadError {
    pub(crate) fn culprit(&self) -> Culprit {
        match self {
            LoadError::Input(_)
            | LoadError::Read(_)
            | LoadError::Scene(_)
            | LoadError::UnknownQuality { .. } => Culprit::Input,
            LoadError::Preset { .. } => Culprit::Machine,
        }
    }
}

#[derive(Debug, Clone)]
pub struct Sequence {
    pub path: PathBuf,
    pub name: String,
    pub set_path: PathBuf,
    pub set: Arc<Scene>,
    /// What a capture reads of the set (see `Scene::content_hash`).
    pub set_hash: ContentHash,
    pub quality: String,
    pub output: PathBuf,
    pub cache: PathBuf,
    /// Explicit Facades, in file order.
    pub facades: Vec<FacadeDef>,
    /// The preset's Facade settings, for Facades planned automatically.
    pub auto_facade: FacadeDef,
    pub shots: Vec<Shot>,
    pub run: RunConfig,
    pub sweep: Option<Sweep>,
    /// Whether the shots' production frames are rendered, and in chunks of how many.
    pub frames: FramesStage,
    /// Whether automatic Facades get the cheapest settings that meet their shots'
    /// budgets (a ladder below `auto_facade`'s), rather than `auto_facade`'s.
    pub select_facades: bool,
}

/// The `frames` stage: every frame of every shot at its production settings.
#[derive(Debug, Clone, Copy, PartialEq, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FramesStage {
    pub render: bool,
    /// Frames per task.
    pub chunk: std::num::NonZeroU32,
}

/// Settings to try for the Facades of some shots: every combination of the axes.
#[derive(Debug, Clone, PartialEq)]
pub struct Sweep {
    /// Shots whose Facades are swept (all of them when the file names none).
    pub shots: Vec<String>,
    /// Each combination, as overrides of a Facade's own settings.
    pub points: Vec<SweepPoint>,
    /// Production spp the points are projected to (empty: each shot's own).
    pub render_spp: Vec<Spp>,
}

/// One combination of a sweep's axes; `None` keeps the Facade's own value.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SweepPoint {
    pub resolution: Option<u32>,
    pub spp: Option<Spp>,
    pub mesh: Option<crate::settings::MeshMode>,
    pub discontinuity: Option<crate::settings::Discontinuity>,
}

impl SweepPoint {
    /// A Facade's settings with this point's values in place of its own.
    pub fn apply(&self, base: &FacadeSettings) -> FacadeSettings {
        let mut s = match self.resolution {
            Some(r) => base.with_resolution(r),
            None => *base,
        };
        if let Some(n) = self.spp {
            s.capture.spp = n;
        }
        if let Some(m) = self.mesh {
            s.mesh.mode = m;
        }
        if let Some(d) = self.discontinuity {
            s.mesh.discontinuity = d;
        }
        s
    }
}

/// A Facade to build: its name and everything that decides its content, checked (the
/// capture point is `settings.capture.at`).
#[derive(Debug, Clone, PartialEq)]
pub struct FacadeDef {
    pub name: String,
    pub settings: FacadeSettings,
}

#[derive(Debug, Clone, PartialEq, Eq)]
pub enum FacadeChoice {
    Named(String),
    Auto,
    None,
}

#[derive(Debug, Clone)]
pub struct Shot {
    pub name: String,
    /// File-name-safe form of the name.
    pub slug: String,
    pub first: i64,
    pub last: i64,
    pub camera: CameraPath,
    pub foreground: Arc<Scene>,
    pub foreground_hash: ContentHash,
    pub facade: FacadeChoice,
    pub mode: FacadeMode,
    /// What its frames are rendered at in production (costs are projected to it).
    pub production: Production,
    pub validate: Validate,
}

impl Shot {
    pub(crate) fn frame_count(&self) -> u64 {
        (self.last - self.first + 1) as u64
    }
}

#[derive(Debug, Clone, PartialEq)]
pub struct Validate {
    pub frames: Vec<i64>,
    pub width: u32,
    pub height: u32,
    /// The first round of every validation render; rounds go on until the render's noise
    /// is below its target ([`Validate::convergence`]), up to `max_spp`.
    pub spp: Spp,
    pub max_spp: Spp,
    pub error_budget: f64,
}

impl Validate {
    /// How far each validation render goes: its noise to a tenth of the budget.
    pub(crate) fn convergence(&self) -> Convergence {
        Convergence {
            first_spp: self.spp,
            max_spp: self.max_spp,
            noise_target: self.error_budget * NOISE_FRACTION_OF_BUDGET,
        }
    }
}

/// A camera per frame: keyframes of position, look_at and fov, linear in between and
/// held outside (a static camera is one key).
#[derive(Debug, Clone, PartialEq)]
pub struct CameraPath {
    pub keys: Vec<CameraKey>,
    pub up: DVec3,
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CameraKey {
    pub frame: i64,
    pub position: DVec3,
    pub look_at: DVec3,
    pub fov: f64,
}

impl CameraPath {
    pub(crate) fn at(&self, frame: i64) -> CameraKey {
        let k = &self.keys;
        if frame <= k[0].frame {
            return CameraKey { frame, ..k[0] };
        }
        for w in k.windows(2) {
            if frame <= w[1].frame {
                let t = (frame - w[0].frame) as f64 / (w[1].frame - w[0].frame) as f64;
                return CameraKey {
                    frame,
                    position: w[0].position.lerp(w[1].position, t),
                    look_at: w[0].look_at.lerp(w[1].look_at, t),
                    fov: w[0].fov + (w[1].fov - w[0].fov) * t,
                };
            }
        }
        CameraKey {
            frame,
            ..*k.last().unwrap()
        }
    }
}

/// A name made safe, short and unique as a file name: a name of letters, digits, `-`,
/// `_` and `.` of at most 48 bytes that starts with neither `-` nor `.` is kept as it is;
/// any other has its unsafe characters replaced by `_`, is cut to 48 bytes and gets 8 hex
/// digits of its SHA-256, so two names never share a slug and none escapes a folder.
pub(crate) fn slug(name: &str) -> String {
    const KEEP: usize = 48;
    let safe = |c: char| c.is_ascii_alphanumeric() || "-_.".contains(c);
    if !name.is_empty()
        && name.len() <= KEEP
        && name.chars().all(safe)
        && !name.starts_with(['-', '.'])
    {
        return name.to_string();
    }
    let mut s: String = name
        .chars()
        .map(|c| if safe(c) { c } else { '_' })
        .take(KEEP)
        .collect();
    if s.is_empty() || s.starts_with(['-', '.']) {
        s.insert(0, '_');
        s.truncate(KEEP);
    }
    let hash = crate::hash::file_hash(name.as_bytes()).hex();
    format!("{s}-{}", &hash[..8])
}

#[cfg(test)]
mod tests {
    #[test]
    fn the_configs_limits_are_the_built_in_defaults() {
        // Limits::default() is what code that runs without the CLI gets; the config
        // documents the same numbers.
        assert_eq!(
            crate::sequence::load::config().limits,
            crate::settings::limits::Limits::default()
        );
    }

    use super::*;

    #[test]
    fn slugs_never_escape_a_folder_and_stay_short_and_unique() {
        assert_eq!(slug("sh010"), "sh010");
        assert_eq!(slug("SQ010_SH020.v2"), "SQ010_SH020.v2");
        for name in [
            "../../etc/passwd",
            "..",
            ".",
            "",
            "a b/c",
            "-rf",
            "ショ",
            "カッ",
            "$(id)",
        ] {
            let s = slug(name);
            assert!(
                s.chars()
                    .all(|c| c.is_ascii_alphanumeric() || "-_.".contains(c))
                    && !s.starts_with(['-', '.'])
                    && s.len() <= 57,
                "{name:?} -> {s:?}"
            );
        }
        assert_ne!(
            slug("ショ"),
            slug("カッ"),
            "names that read alike stay apart"
        );
        assert_ne!(slug("a b"), slug("a_b"));
        let long = "x".repeat(200);
        assert_eq!(slug(&long).len(), 57);
        assert_ne!(slug(&long), slug(&"x".repeat(199)));
    }

    #[test]
    fn an_unknown_quality_override_lists_the_presets() {
        let text = "sequence: t\nset: set.yaml\nquality: final\nshots: []\n";
        let overrides = Overrides {
            quality: Some("best".into()),
            ..Default::default()
        };
        let e = load_str(text, std::path::Path::new("seq.yaml"), &overrides).unwrap_err();
        let LoadError::UnknownQuality { name, known } = &e else {
            panic!("expected UnknownQuality, got {e:?}");
        };
        assert_eq!(name, "best");
        let presets: Vec<String> = load::config().presets.into_keys().collect();
        assert!(presets.len() >= 2 && *known == presets, "{known:?}");
        let message = e.to_string();
        assert!(
            message.contains("`best`") && presets.iter().all(|p| message.contains(p.as_str())),
            "{message}"
        );
        assert!(
            !message.contains("--"),
            "library messages name no flag: {message}"
        );
        assert_eq!(e.culprit(), Culprit::Input);
    }

    #[test]
    fn camera_paths_interpolate_and_hold() {
        let key = |frame, x: f64, fov| CameraKey {
            frame,
            position: DVec3::new(x, 0.0, 0.0),
            look_at: DVec3::new(x, 0.0, -1.0),
            fov,
        };
        let p = CameraPath {
            keys: vec![key(1, 0.0, 40.0), key(11, 10.0, 60.0)],
            up: DVec3::Y,
        };
        assert_eq!(p.at(6).position.x, 5.0);
        assert_eq!(p.at(6).fov, 50.0);
        assert_eq!(p.at(-3).position.x, 0.0);
        assert_eq!(p.at(20).position.x, 10.0);
    }
}
