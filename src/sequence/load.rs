//! Sequence file -> [`Sequence`], with every check a coordinator's typo deserves.

use super::yaml::{self, ConfigFile, FrameSel, Preset, SequenceFile, ShotSpec};
use super::{
    CAPTURE_SEED, CameraKey, CameraPath, DEFAULT_CONFIG, FacadeChoice, FacadeDef, LoadError,
    Sequence, Shot, Validate,
};
use crate::error::{FileLoc, InputError, from_yaml_error};
use crate::scene::yaml::SceneFile;
use crate::settings::{
    self, CaptureSettings, FacadeSettings, MaxDepth, MeshMode, MeshSettings, Setting, SettingError,
};
use glam::DVec3;
use serde_saphyr::{Location, Spanned};
use std::collections::HashSet;
use std::path::{Path, PathBuf};
use std::sync::Arc;

type Result<T, E = LoadError> = std::result::Result<T, E>;

/// Command-line settings that win over the sequence's and the config's.
#[derive(Debug, Clone, Default)]
pub struct Overrides {
    pub quality: Option<String>,
    pub output: Option<PathBuf>,
    pub cache: Option<PathBuf>,
    pub workers: Option<usize>,
    pub backend: Option<crate::settings::Backend>,
}

pub fn config() -> ConfigFile {
    serde_saphyr::from_str(DEFAULT_CONFIG).expect("config/default.yaml is checked by a test")
}

/// The limits in force: config/default.yaml's, under the `limits:` of the file that the
/// `FACADE_CONFIG` environment variable names, if it names one (docs/limits.md).
pub fn limits_from_config() -> Result<settings::limits::Limits> {
    let defaults = config().limits;
    let Some(path) = std::env::var_os("FACADE_CONFIG").filter(|p| !p.is_empty()) else {
        return Ok(defaults);
    };
    let path = PathBuf::from(path);
    let text = crate::fsread::read_yaml(&path, defaults.yaml_bytes)
        .map_err(|e| LoadError::from_yaml_read(e, &path))?;
    let user: yaml::UserConfig =
        serde_saphyr::from_str_with_options(&text, settings::limits::yaml_options_for(&defaults))
            .map_err(|e| from_yaml_error(&path, &text, &e))?;
    Ok(user.limits.unwrap_or(defaults))
}

pub fn load_file(path: &Path, overrides: &Overrides) -> Result<Sequence> {
    let text = crate::fsread::read_yaml(path, settings::limits::get().yaml_bytes)
        .map_err(|e| LoadError::from_yaml_read(e, path))?;
    load_str(&text, path, overrides)
}

pub fn load_str(text: &str, path: &Path, overrides: &Overrides) -> Result<Sequence> {
    let mut file: SequenceFile =
        serde_saphyr::from_str_with_options(text, settings::limits::yaml_options())
            .map_err(|e| from_yaml_error(path, text, &e))?;
    let dir = path
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."))
        .to_path_buf();
    let cx = Cx { path };
    let config = config();
    cx.name(&file.sequence, "sequence")?;

    let (quality, at) = match (&overrides.quality, &file.quality) {
        (Some(q), _) => (q.clone(), None),
        (None, Some(q)) => (q.value.clone(), Some(q.referenced)),
        (None, None) => (config.quality.clone(), None),
    };
    let Some(preset) = config.presets.get(&quality).cloned() else {
        let unknown = LoadError::UnknownQuality {
            name: quality,
            known: config.presets.keys().cloned().collect(),
        };
        return Err(match at {
            Some(l) => InputError::new(cx.loc(&l), unknown.to_string()).into(),
            None => unknown,
        });
    };

    let set_path = dir.join(&file.set.value);
    if !set_path.is_file() {
        return Err(input(
            cx.loc(&file.set.referenced),
            format!("the set {} does not exist", set_path.display()),
        ));
    }
    let set = crate::scene::load_file(&set_path)?;
    if set.facade.is_some() {
        return Err(input(
            cx.loc(&file.set.referenced),
            format!(
                "the set {} places a Facade: a set is what Facades are baked from, so it can't use one (remove its `facade:`)",
                set_path.display()
            ),
        ));
    }
    let set_hash = set.content_hash();

    let mut facades = Vec::new();
    let mut names = HashSet::new();
    for f in &file.facades {
        cx.name(&f.name, "Facade")?;
        if !names.insert(f.name.value.clone()) || f.name.value == "auto" || f.name.value == "none" {
            return Err(input(
                cx.loc(&f.name.referenced),
                format!(
                    "the Facade name `{}` is taken (duplicate, or `auto`/`none`)",
                    f.name.value
                ),
            ));
        }
        facades.push(cx.facade(f, &preset)?);
    }
    // Planned Facades take their capture point from the shots they serve.
    let auto_facade = FacadeDef {
        name: "auto".into(),
        settings: facade_settings(DVec3::ZERO, &preset.facade),
    };
    auto_facade
        .settings
        .check()
        .map_err(|source| LoadError::Preset {
            quality: quality.clone(),
            source,
        })?;
    let resolution = match &file.resolution {
        Some(r) if r.value[0] == 0 || r.value[1] == 0 => {
            return Err(input(
                cx.loc(&r.referenced),
                "expected a resolution of at least 1x1",
            ));
        }
        Some(r) => {
            let [w, h] = r.value;
            settings::limits::check_image(w, h).map_err(|m| input(cx.loc(&r.referenced), m))?;
            r.value
        }
        None => preset.resolution,
    };
    let production_spp = match &file.spp {
        None => preset.spp,
        Some(n) => {
            settings::check_spp(n.value).map_err(|e| input(cx.loc(&n.referenced), e.message))?
        }
    };

    let sweep = match &file.sweep {
        None => None,
        Some(s) => Some(cx.sweep(s, &facades, &auto_facade, &file.shots)?),
    };
    let mut shots = Vec::new();
    let mut shot_names = HashSet::new();
    let mut slugs = HashSet::new();
    for s in std::mem::take(&mut file.shots) {
        cx.name(&s.name, "shot")?;
        if !shot_names.insert(s.name.value.clone()) {
            return Err(input(
                cx.loc(&s.name.referenced),
                format!("duplicate shot name `{}`", s.name.value),
            ));
        }
        let at = s.name.referenced;
        let shot = cx.shot(s, &preset, resolution, production_spp, &facades)?;
        if !slugs.insert(shot.slug.clone()) {
            return Err(input(
                cx.loc(&at),
                format!(
                    "shot `{}` would share the output folder `{}` with another shot",
                    shot.name, shot.slug
                ),
            ));
        }
        shots.push(shot);
    }
    if shots.is_empty() {
        return Err(input(
            FileLoc::new(path, 1, 1),
            "a sequence needs at least one shot under `shots:`",
        ));
    }

    let output = overrides.output.clone().unwrap_or_else(|| {
        file.output
            .as_ref()
            .map_or_else(|| PathBuf::from("facade-out"), PathBuf::from)
    });
    let cache = overrides.cache.clone().unwrap_or_else(|| {
        file.cache
            .as_ref()
            .map_or_else(|| dir.join(".facade-cache"), |c| dir.join(c))
    });
    let mut run = config.run.clone();
    if let Some(r) = file.run.take() {
        if let Some(b) = r.backend {
            run.backend = b;
        }
        if let Some(w) = r.workers {
            run.workers = w;
        }
        if let Some(n) = r.retries {
            run.retries = n;
        }
        if let Some(t) = r.task_timeout_s {
            if !(t.value.is_finite() && t.value > 0.0) {
                return Err(input(
                    cx.loc(&t.referenced),
                    format!(
                        "expected a time limit in seconds greater than 0, found {}",
                        t.value
                    ),
                ));
            }
            run.task_timeout_s = Some(t.value);
        }
        if let Some(s) = r.slurm {
            let c = &s.value;
            if c.max_jobs == 0 || c.tasks_per_job == 0 || c.cpus_per_task == 0 {
                return Err(input(
                    cx.loc(&s.referenced),
                    "expected max_jobs, tasks_per_job and cpus_per_task of at least 1",
                ));
            }
            if !(c.poll_seconds.is_finite() && c.poll_seconds > 0.0) {
                return Err(input(
                    cx.loc(&s.referenced),
                    format!(
                        "expected poll_seconds greater than 0, found {}",
                        c.poll_seconds
                    ),
                ));
            }
            run.slurm = s.value;
        }
    }
    if let Some(w) = overrides.workers {
        run.workers = w;
    }
    if let Some(b) = overrides.backend {
        run.backend = b;
    }
    Ok(Sequence {
        path: path.to_path_buf(),
        name: file.sequence.value.clone(),
        set_path,
        set: Arc::new(set),
        set_hash,
        quality,
        output,
        cache,
        facades,
        auto_facade,
        shots,
        run,
        sweep,
        frames: file.frames.unwrap_or(preset.frames),
        select_facades: file.select_facades.unwrap_or(preset.facade.select),
    })
}

fn input(loc: FileLoc, message: impl Into<String>) -> LoadError {
    InputError::new(loc, message).into()
}

struct Cx<'a> {
    path: &'a Path,
}

fn v3(v: &crate::scene::yaml::Vec3Spec) -> DVec3 {
    DVec3::new(v[0].0, v[1].0, v[2].0)
}

impl Cx<'_> {
    /// A name that becomes part of file names and task ids: not empty, not too long.
    fn name(&self, name: &Spanned<String>, what: &str) -> Result<()> {
        let n = name.value.len();
        if n == 0 || n > settings::limits::get().name_bytes {
            return self.err(
                &name.referenced,
                format!(
                    "expected a {what} name of 1 to {} bytes, found {n}",
                    settings::limits::get().name_bytes
                ),
            );
        }
        Ok(())
    }

    fn loc(&self, l: &Location) -> FileLoc {
        FileLoc::new(self.path, l.line(), l.column())
    }

    fn err<T>(&self, l: &Location, m: impl Into<String>) -> Result<T> {
        Err(input(self.loc(l), m))
    }

    /// An explicit Facade: the preset's settings overridden key by key, checked once; a
    /// setting that fails points at its key (or at the entry's name if the preset set it).
    fn facade(&self, f: &yaml::FacadeEntry, preset: &Preset) -> Result<FacadeDef> {
        let key = |s: Setting| {
            let written = match s {
                Setting::CapturePoint => Some(&f.at.referenced),
                Setting::Resolution => f.resolution.as_ref().map(|r| &r.referenced),
                Setting::Tiles => f.tiles.as_ref().map(|t| &t.referenced),
                Setting::Spp => f.spp.as_ref().map(|s| &s.referenced),
                Setting::Mesh => f.mesh.as_ref().map(|m| &m.referenced),
                Setting::MaxDepth | Setting::SkyDistance => None,
            };
            self.loc(written.unwrap_or(&f.name.referenced))
        };
        let bad = |e: SettingError| InputError::new(key(e.setting), e.message);
        let mut s = facade_settings(v3(&f.at.value), &preset.facade);
        if let Some(r) = &f.resolution {
            s.capture.resolution = r.value;
        }
        if let Some(t) = &f.tiles {
            s.capture.tiles = t.value;
        }
        if let Some(n) = &f.spp {
            s.capture.spp = settings::check_spp(n.value).map_err(bad)?;
        }
        if let Some(m) = &f.mesh {
            s.mesh.mode = m.value.parse::<MeshMode>().map_err(bad)?;
        }
        if let Some(d) = f.discontinuity {
            s.mesh.discontinuity = d;
        }
        s.check().map_err(bad)?;
        Ok(FacadeDef {
            name: f.name.value.clone(),
            settings: s,
        })
    }

    /// The sweep's points: every combination of its axes, each checked against every
    /// Facade it could apply to (the automatic ones have the preset's settings).
    fn sweep(
        &self,
        s: &Spanned<yaml::SweepSpec>,
        facades: &[FacadeDef],
        auto: &FacadeDef,
        shots: &[ShotSpec],
    ) -> Result<super::Sweep> {
        let a = &s.value.axes.value;
        let mut points = vec![super::SweepPoint::default()];
        fn expand<T: Copy>(
            points: Vec<super::SweepPoint>,
            values: &[T],
            set: impl Fn(&mut super::SweepPoint, T),
        ) -> Vec<super::SweepPoint> {
            let mut out = Vec::with_capacity(points.len() * values.len());
            for p in points {
                for &v in values {
                    let mut q = p;
                    set(&mut q, v);
                    out.push(q);
                }
            }
            out
        }
        let nonempty = |l: &Location, n: usize| -> Result<()> {
            if n == 0 {
                return self.err(l, "expected at least one value on a sweep axis");
            }
            Ok(())
        };
        if let Some(r) = &a.resolution {
            nonempty(&r.referenced, r.value.len())?;
            points = expand(points, &r.value, |p, v| p.resolution = Some(v));
        }
        if let Some(n) = &a.spp {
            nonempty(&n.referenced, n.value.len())?;
            let spp: Vec<settings::Spp> = n
                .value
                .iter()
                .map(|&v| {
                    settings::check_spp(v).map_err(|e| input(self.loc(&n.referenced), e.message))
                })
                .collect::<Result<_>>()?;
            points = expand(points, &spp, |p, v| p.spp = Some(v));
        }
        if let Some(m) = &a.mesh {
            nonempty(&m.referenced, m.value.len())?;
            let modes: Vec<MeshMode> = m
                .value
                .iter()
                .map(|v| {
                    v.parse::<MeshMode>()
                        .map_err(|e| input(self.loc(&m.referenced), e.message))
                })
                .collect::<Result<_>>()?;
            points = expand(points, &modes, |p, v| p.mesh = Some(v));
        }
        if let Some(d) = &a.discontinuity {
            nonempty(&d.referenced, d.value.len())?;
            points = expand(points, &d.value, |p, v| p.discontinuity = Some(v));
        }
        let render_spp = match &a.render_spp {
            None => Vec::new(),
            Some(n) => {
                nonempty(&n.referenced, n.value.len())?;
                n.value
                    .iter()
                    .map(|&v| {
                        settings::check_spp(v)
                            .map_err(|e| input(self.loc(&n.referenced), e.message))
                    })
                    .collect::<Result<_>>()?
            }
        };
        let max_points = settings::limits::get().sweep_points;
        if points.len() > max_points {
            return self.err(
                &s.value.axes.referenced,
                format!(
                    "the sweep has {} combinations; at most {max_points} are allowed (limits.sweep_points)",
                    points.len()
                ),
            );
        }
        // A combination that no Facade could be built with is refused here, at the axes.
        for p in &points {
            for f in facades.iter().chain(std::iter::once(auto)) {
                if let Err(e) = p.apply(&f.settings).check() {
                    return self.err(
                        &s.value.axes.referenced,
                        format!(
                            "a sweep combination fails for Facade `{}`: {}: {}",
                            f.name,
                            e.setting.describe(),
                            e.message
                        ),
                    );
                }
            }
        }
        let names: Vec<String> = match &s.value.shots {
            None => Vec::new(),
            Some(list) => {
                for n in list {
                    if !shots.iter().any(|s| s.name.value == n.value) {
                        return self.err(
                            &n.referenced,
                            format!(
                                "the sweep names shot `{}`, which the sequence does not have",
                                n.value
                            ),
                        );
                    }
                }
                list.iter().map(|n| n.value.clone()).collect()
            }
        };
        Ok(super::Sweep {
            shots: names,
            points,
            render_spp,
        })
    }

    fn shot(
        &self,
        mut s: ShotSpec,
        preset: &Preset,
        resolution: [u32; 2],
        production_spp: settings::Spp,
        facades: &[FacadeDef],
    ) -> Result<Shot> {
        let [first, last] = s.frames.value;
        if last < first {
            return self.err(
                &s.frames.referenced,
                format!("the frame range ends ({last}) before it starts ({first})"),
            );
        }
        let camera = self.camera(&s.camera)?;
        // The fragment's own types are the scene file's: its resolver does the checks and
        // its messages point into the sequence file.
        let fragment = match s.foreground.take() {
            Some(f) => SceneFile {
                materials: f.value.materials,
                objects: f.value.objects,
                ..empty_scene_file()
            },
            None => empty_scene_file(),
        };
        let foreground = crate::scene::load::resolve_file(fragment, self.path)?;
        let foreground_hash = foreground.content_hash();
        let facade = match &s.facade {
            None => FacadeChoice::Auto,
            Some(f) if f.value == "auto" => FacadeChoice::Auto,
            Some(f) if f.value == "none" => FacadeChoice::None,
            Some(f) => {
                if !facades.iter().any(|x| x.name == f.value) {
                    let known: Vec<&str> = facades.iter().map(|x| x.name.as_str()).collect();
                    return self.err(&f.referenced, format!("no Facade named `{}`; the sequence defines: {} (or use `auto` or `none`)", f.value, if known.is_empty() { "none".to_string() } else { known.join(", ") }));
                }
                FacadeChoice::Named(f.value.clone())
            }
        };
        let d = &preset.validate;
        let v = s.validate.as_ref();
        let sel = v.and_then(|v| v.frames.as_ref());
        let mut frames = Vec::new();
        for f in sel.map_or(&d.frames, |f| &f.value) {
            let n = match f {
                FrameSel::First => first,
                FrameSel::Middle => first + (last - first) / 2,
                FrameSel::Last => last,
                FrameSel::Number(n) => *n,
            };
            if n < first || n > last {
                return self.err(
                    &sel.unwrap().referenced,
                    format!("validated frame {n} is outside the shot's frames {first}..{last}"),
                );
            }
            if !frames.contains(&n) {
                frames.push(n);
            }
        }
        let scale = v
            .and_then(|v| v.resolution_scale.as_ref())
            .map_or(d.resolution_scale, |s| s.value.0);
        if !(scale > 0.0 && scale <= 4.0) {
            return self.err(
                &v.unwrap().resolution_scale.as_ref().unwrap().referenced,
                format!("expected a resolution scale in (0, 4], found {scale}"),
            );
        }
        let spp = match v.and_then(|v| v.spp.as_ref()) {
            None => d.spp,
            Some(n) => match settings::check_spp(n.value) {
                Ok(spp) => spp,
                Err(e) => return self.err(&n.referenced, e.message),
            },
        };
        let max_spp = match v.and_then(|v| v.max_spp.as_ref()) {
            None => d.max_spp.max(spp),
            Some(n) => match settings::check_spp(n.value) {
                Ok(m) if m >= spp => m,
                Ok(m) => {
                    return self.err(
                        &n.referenced,
                        format!("expected a max_spp of at least the first round's spp ({spp}), found {m}"),
                    );
                }
                Err(e) => return self.err(&n.referenced, e.message),
            },
        };
        let budget = v
            .and_then(|v| v.error_budget.as_ref())
            .map_or(d.error_budget, |b| b.value.0);
        if !(budget.is_finite() && budget > 0.0) {
            return self.err(
                &v.unwrap().error_budget.as_ref().unwrap().referenced,
                format!("expected a positive error budget (a relMSE, e.g. 0.05), found {budget}"),
            );
        }
        let px = |n: u32| ((n as f64 * scale).round() as u32).max(1);
        if let Err(m) = settings::limits::check_image(px(resolution[0]), px(resolution[1])) {
            let at = v
                .and_then(|v| v.resolution_scale.as_ref())
                .map_or(&s.name.referenced, |r| &r.referenced);
            return self.err(at, format!("the validation image is too large: {m}"));
        }
        Ok(Shot {
            name: s.name.value.clone(),
            slug: super::slug(&s.name.value),
            first,
            last,
            camera,
            foreground: Arc::new(foreground),
            foreground_hash,
            facade,
            mode: s.mode,
            production: settings::Production {
                width: resolution[0],
                height: resolution[1],
                spp: production_spp,
            },
            validate: Validate {
                frames,
                width: px(resolution[0]),
                height: px(resolution[1]),
                spp,
                max_spp,
                error_budget: budget,
            },
        })
    }

    fn camera(&self, c: &serde_saphyr::Spanned<yaml::ShotCamera>) -> Result<CameraPath> {
        let v = &c.value;
        let up = v.up.as_ref().map_or(DVec3::Y, v3);
        let keys: Vec<CameraKey> = match (&v.keys, &v.position, &v.look_at, &v.fov) {
            (Some(spanned), None, None, None) => {
                let keys = match &spanned.value {
                    Some(keys) if !keys.is_empty() => keys,
                    _ => {
                        return self.err(
                            &spanned.referenced,
                            "`keys` needs a list of at least one keyframe (each with frame, position, look_at, fov)",
                        );
                    }
                };
                let mut out: Vec<CameraKey> = Vec::new();
                for k in keys {
                    if let Some(prev) = out.last()
                        && k.value.frame <= prev.frame {
                            return self.err(&k.referenced, format!("keyframes must have increasing frames ({} follows {})", k.value.frame, prev.frame));
                        }
                    out.push(CameraKey { frame: k.value.frame, position: v3(&k.value.position), look_at: v3(&k.value.look_at), fov: k.value.fov.0 });
                }
                out
            }
            (None, Some(p), Some(l), Some(f)) => vec![CameraKey { frame: 0, position: v3(p), look_at: v3(l), fov: f.0 }],
            _ => return self.err(&c.referenced, "a shot camera needs `position`, `look_at` and `fov`, or `keys` (each with frame, position, look_at, fov)"),
        };
        for k in &keys {
            if (k.look_at - k.position).length() <= 1e-12 * k.position.length().max(1.0) {
                return self.err(
                    &c.referenced,
                    format!(
                        "the camera looks at its own position {} (frame {})",
                        k.position, k.frame
                    ),
                );
            }
            if up.cross(k.look_at - k.position).length()
                <= 1e-9 * up.length() * (k.look_at - k.position).length()
            {
                return self.err(&c.referenced, "`up` is parallel to the view direction");
            }
            if !(k.fov > 0.0 && k.fov < 180.0) {
                return self.err(
                    &c.referenced,
                    format!(
                        "expected a field of view strictly between 0 and 180 degrees, found {}",
                        k.fov
                    ),
                );
            }
        }
        Ok(CameraPath { keys, up })
    }
}

/// A preset's Facade settings at `at`, with the orchestrator's capture seed and unbounded
/// depth (not checked).
fn facade_settings(at: DVec3, d: &yaml::FacadeDefaults) -> FacadeSettings {
    FacadeSettings {
        capture: CaptureSettings {
            at,
            resolution: d.resolution,
            tiles: d.tiles,
            spp: d.spp,
            seed: CAPTURE_SEED,
            max_depth: MaxDepth::Unbounded,
        },
        mesh: MeshSettings {
            mode: d.mesh,
            discontinuity: d.discontinuity,
            sky_distance: None,
        },
    }
}

fn empty_scene_file() -> SceneFile {
    SceneFile {
        materials: Default::default(),
        objects: Vec::new(),
        cameras: Default::default(),
        environment: None,
        sun: None,
        facade: None,
        light_sampler: Default::default(),
    }
}
