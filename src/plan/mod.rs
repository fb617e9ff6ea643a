//! The planner: a sequence -> a DAG of content-hashed tasks. Pure: it reads the loaded
//! sequence (and the set's geometry, for Facade reuse) and does no I/O.
//!
//! capture tile (Facade x face x tile) -> assemble face -> mesh face -> Facade asset ->
//! validation render (shot x frame x {full set, Facade}) -> shot metrics -> report.
//!
//! A task's key is the SHA-256 of one explicit struct ([`KeyInput`]): its kind and that
//! kind's code version, its parameters, the content hashes of what it reads (the set's or
//! a foreground's *meaning*, so comments, formatting, key order and names change nothing)
//! and its upstream tasks' keys, sorted. A capture tile reads the set and its capture
//! settings, so no shot can change its key; a shot's render reads that shot only.

pub(crate) mod reuse;

use crate::cubemap::Face;
use crate::hash::{ContentHash, TaskKey, hash_json};
use crate::scene::FacadeMode;
use crate::sequence::{FacadeDef, Sequence};
use crate::settings::{CaptureSettings, Convergence, FacadeSettings, MeshSettings, Production};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TaskKind {
    CaptureTile,
    AssembleFace,
    MeshFace,
    FacadeAsset,
    FacadeSelect,
    ValidationRender,
    FrameChunk,
    ShotMetrics,
    Report,
}

impl TaskKind {
    pub(crate) const ALL: [TaskKind; 9] = [
        TaskKind::CaptureTile,
        TaskKind::AssembleFace,
        TaskKind::MeshFace,
        TaskKind::FacadeAsset,
        TaskKind::FacadeSelect,
        TaskKind::ValidationRender,
        TaskKind::FrameChunk,
        TaskKind::ShotMetrics,
        TaskKind::Report,
    ];

    pub(crate) fn name(self) -> &'static str {
        match self {
            TaskKind::CaptureTile => "capture_tile",
            TaskKind::AssembleFace => "assemble_face",
            TaskKind::MeshFace => "mesh_face",
            TaskKind::FacadeAsset => "facade_asset",
            TaskKind::FacadeSelect => "facade_select",
            TaskKind::ValidationRender => "validation_render",
            TaskKind::FrameChunk => "frame_chunk",
            TaskKind::ShotMetrics => "shot_metrics",
            TaskKind::Report => "report",
        }
    }

    /// Whether the kind's output is a Facade asset (`asset/`) that renders read: a built
    /// one, or the one a selection chose.
    pub(crate) fn outputs_asset(self) -> bool {
        matches!(self, TaskKind::FacadeAsset | TaskKind::FacadeSelect)
    }

    /// Bump when the kind's code changes what it produces: every key of that kind (and
    /// downstream) changes with it.
    pub(crate) fn version(self) -> u32 {
        match self {
            // 5: a sky map is sampled in blocks of texels where its light is smooth
            // (`render::lights::sampling_blocks`): the same expectation, other noise; the
            // sky light's own texels and tables count in the memory figure. 4: a
            // pixel's camera rays are traced together, and a ray through an edge two
            // triangles share at one distance may shade the other of the two
            // (`render::traversal::closest_hits_from_origin`). 3: light sampling draws
            // from 53-bit uniforms (its discrete choices were off their pmf in large
            // tables: docs/accuracy.md, section 5). 2: renders converge to a noise target
            // and write their mask.
            TaskKind::ValidationRender => 5,
            // 4, 3 and 2, for the same changes.
            TaskKind::CaptureTile | TaskKind::FrameChunk => 4,
            // 2: metrics give the bias with an interval, a verdict and production costs.
            TaskKind::ShotMetrics | TaskKind::Report => 2,
            _ => 1,
        }
    }
}

/// What a task reads that is not another task's output: its role in the key.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum InputRole {
    /// The sequence's set (capture tiles, full-set renders).
    Set,
    /// A shot's foreground (validation renders).
    Foreground,
}

impl std::fmt::Display for InputRole {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            InputRole::Set => "set",
            InputRole::Foreground => "foreground",
        })
    }
}

/// Everything that goes into a task's key, and nothing else: with its upstream entries
/// and the scenes its `inputs` name (both in the cache), everything the task reads.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct KeyInput {
    pub kind: TaskKind,
    pub version: u32,
    pub(crate) params: TaskParams,
    /// Content hashes of the scenes the task reads, by role (the cache stores them).
    pub inputs: BTreeMap<InputRole, ContentHash>,
    pub upstream: Vec<TaskKey>,
}

impl<'de> Deserialize<'de> for KeyInput {
    /// The parameters are read as their kind's type, here, once.
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        #[derive(Deserialize)]
        struct Raw {
            kind: TaskKind,
            version: u32,
            params: serde_json::Value,
            inputs: BTreeMap<InputRole, ContentHash>,
            upstream: Vec<TaskKey>,
        }
        let r = Raw::deserialize(d)?;
        let params = TaskParams::read(r.kind, r.params).map_err(|e| {
            serde::de::Error::custom(format!("the parameters of a {} task: {e}", r.kind.name()))
        })?;
        Ok(KeyInput {
            kind: r.kind,
            version: r.version,
            params,
            inputs: r.inputs,
            upstream: r.upstream,
        })
    }
}

/// A task's parameters, one type per kind: what the planner decided for it. Serialised
/// as the inner type alone (the key is the hash of that), read back by the task's kind
/// ([`TaskParams::read`]).
#[derive(Debug, Clone, Serialize, PartialEq)]
#[serde(untagged)]
pub(crate) enum TaskParams {
    CaptureTile(CaptureTileParams),
    AssembleFace(FaceParams),
    MeshFace(MeshParams),
    FacadeAsset(AssetParams),
    FacadeSelect(SelectParams),
    ValidationRender(RenderParams),
    FrameChunk(FrameChunkParams),
    ShotMetrics(MetricsParams),
    Report(ReportParams),
}

impl TaskParams {
    pub(crate) fn kind(&self) -> TaskKind {
        match self {
            TaskParams::CaptureTile(_) => TaskKind::CaptureTile,
            TaskParams::AssembleFace(_) => TaskKind::AssembleFace,
            TaskParams::MeshFace(_) => TaskKind::MeshFace,
            TaskParams::FacadeAsset(_) => TaskKind::FacadeAsset,
            TaskParams::FacadeSelect(_) => TaskKind::FacadeSelect,
            TaskParams::ValidationRender(_) => TaskKind::ValidationRender,
            TaskParams::FrameChunk(_) => TaskKind::FrameChunk,
            TaskParams::ShotMetrics(_) => TaskKind::ShotMetrics,
            TaskParams::Report(_) => TaskKind::Report,
        }
    }

    /// Reads parameters written for a task of `kind`.
    pub(crate) fn read(kind: TaskKind, v: serde_json::Value) -> serde_json::Result<TaskParams> {
        use serde_json::from_value as of;
        Ok(match kind {
            TaskKind::CaptureTile => TaskParams::CaptureTile(of(v)?),
            TaskKind::AssembleFace => TaskParams::AssembleFace(of(v)?),
            TaskKind::MeshFace => TaskParams::MeshFace(of(v)?),
            TaskKind::FacadeAsset => TaskParams::FacadeAsset(of(v)?),
            TaskKind::FacadeSelect => TaskParams::FacadeSelect(of(v)?),
            TaskKind::ValidationRender => TaskParams::ValidationRender(of(v)?),
            TaskKind::FrameChunk => TaskParams::FrameChunk(of(v)?),
            TaskKind::ShotMetrics => TaskParams::ShotMetrics(of(v)?),
            TaskKind::Report => TaskParams::Report(of(v)?),
        })
    }

    /// As JSON (what the key hashes), for showing what changed between two plans.
    pub(crate) fn to_value(&self) -> serde_json::Value {
        serde_json::to_value(self).expect("task parameters serialise")
    }
}

/// A task's code was handed another kind's parameters (the plan and the code disagree).
#[derive(Debug, thiserror::Error)]
#[error("expected the parameters of a {} task, found a {} task's", expected.name(), found.name())]
pub struct WrongParams {
    pub expected: TaskKind,
    pub found: TaskKind,
}

/// Accessors for the one kind a task's code expects.
macro_rules! params_as {
    ($($fn:ident: $variant:ident => $ty:ty),* $(,)?) => {
        impl TaskParams {
            $(pub(crate) fn $fn(&self) -> Result<&$ty, WrongParams> {
                match self {
                    TaskParams::$variant(p) => Ok(p),
                    other => Err(WrongParams { expected: TaskKind::$variant, found: other.kind() }),
                }
            })*
        }
    };
}
params_as! {
    capture_tile: CaptureTile => CaptureTileParams,
    face: AssembleFace => FaceParams,
    mesh: MeshFace => MeshParams,
    asset: FacadeAsset => AssetParams,
    select: FacadeSelect => SelectParams,
    render: ValidationRender => RenderParams,
    frame_chunk: FrameChunk => FrameChunkParams,
    metrics: ShotMetrics => MetricsParams,
    report: Report => ReportParams,
}

impl KeyInput {
    pub(crate) fn key(&self) -> TaskKey {
        TaskKey(hash_json(self))
    }
}

#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub(crate) struct CaptureTileParams {
    pub capture: CaptureSettings,
    pub face: Face,
    pub tx: u32,
    pub ty: u32,
}

#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub(crate) struct FaceParams {
    pub face: Face,
    pub resolution: u32,
    pub tiles: u32,
}

#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub(crate) struct MeshParams {
    pub face: Face,
    pub mesh: MeshSettings,
}

#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub(crate) struct AssetParams {
    pub settings: FacadeSettings,
}

#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub(crate) struct CameraParams {
    pub position: [f64; 3],
    pub look_at: [f64; 3],
    pub up: [f64; 3],
    pub fov: f64,
    pub width: u32,
    pub height: u32,
}

#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub(crate) enum Variant {
    /// The full set plus the foreground: the reference.
    Full,
    /// The Facade (upstream) plus the foreground.
    Facade,
}

/// Which pixels a validation measures: in `lighting` mode only the foreground's (the
/// Facade render is empty behind it), in `visible` mode the whole frame.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub(crate) enum Measured {
    Foreground,
    Frame,
}

impl Measured {
    pub(crate) fn of(mode: FacadeMode) -> Measured {
        match mode {
            FacadeMode::Lighting => Measured::Foreground,
            FacadeMode::Visible => Measured::Frame,
        }
    }
}

#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub(crate) struct RenderParams {
    pub variant: Variant,
    pub mode: FacadeMode,
    pub camera: CameraParams,
    pub convergence: Convergence,
    pub measured: Measured,
    pub seed: u64,
}

/// A chunk of a shot's production frames: rendered at its production settings with its
/// Facade (or the full set, without one).
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub(crate) struct FrameChunkParams {
    pub variant: Variant,
    pub mode: FacadeMode,
    /// The shot's file-name-safe name: frames are `<slug>.####.exr`.
    pub slug: String,
    pub frames: Vec<(i64, CameraParams)>,
    pub spp: crate::settings::Spp,
    pub seed: u64,
}

#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub(crate) struct MetricsParams {
    pub frames: u64,
    pub production: Production,
    pub validated: Vec<i64>,
    pub error_budget: f64,
    pub mode: FacadeMode,
    /// Number of shots the Facade serves (its build cost is shared among them).
    pub facade_shared_by: u32,
    /// Set for a sweep point's metrics: the Facade variant they measure.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sweep: Option<SweepMetrics>,
}

/// An automatic Facade's selection: its candidates' settings, cheapest-capture first.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub(crate) struct SelectParams {
    pub facade: String,
    pub candidates: Vec<FacadeSettings>,
    pub shots: Vec<String>,
}

/// The settings an automatic Facade's selection tries, from what its shots need: a
/// face pixel need not be finer than the finest pixel of a shot that shows it (`visible`
/// shots: 90 degrees over the face against the shot's horizontal fov over its width),
/// and no finer than the preset's. Below that, halving down to a sixteenth (8 at least), at
/// the preset's capture spp and mesh, with tiles of the preset's size
/// ([`FacadeSettings::with_resolution`]), so that a coarser candidate is fewer tasks
/// and a sweep point at the same resolution shares its capture.
pub(crate) fn candidates(
    base: &FacadeSettings,
    shots: &[&crate::sequence::Shot],
) -> Vec<FacadeSettings> {
    let need = shots
        .iter()
        .filter(|s| s.mode == FacadeMode::Visible)
        .map(|s| {
            let fov = s
                .camera
                .keys
                .iter()
                .map(|k| k.fov)
                .fold(f64::INFINITY, f64::min);
            (90.0 * s.production.width as f64 / fov.max(1e-6)).ceil() as u32
        })
        .max();
    let top = need.map_or(base.capture.resolution, |n| {
        n.max(8).next_power_of_two().min(base.capture.resolution)
    });
    let mut out = Vec::new();
    for res in [top / 16, top / 8, top / 4, top / 2, top] {
        if res < 8 || (res != base.capture.resolution && base.mesh.check(res).is_err()) {
            continue;
        }
        let s = base.with_resolution(res);
        if s.check().is_ok() && !out.contains(&s) {
            out.push(s);
        }
    }
    if out.is_empty() {
        out.push(*base);
    }
    out
}

impl MetricsParams {
    /// A shot's metrics over its distinct validated frames (`validation_renders` gives
    /// them), its Facade shared by `shared_by` shots; `sweep` for a variant's.
    fn of(
        shot: &crate::sequence::Shot,
        validated: Vec<i64>,
        shared_by: u32,
        sweep: Option<SweepMetrics>,
    ) -> MetricsParams {
        MetricsParams {
            frames: shot.frame_count(),
            production: shot.production,
            validated,
            error_budget: shot.validate.error_budget,
            mode: shot.mode,
            facade_shared_by: shared_by,
            sweep,
        }
    }
}

/// The Facade a sweep point's metrics measure: a swept Facade with the point's settings.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub(crate) struct SweepMetrics {
    pub shot: String,
    /// The swept Facade's own name.
    pub facade: String,
    pub settings: FacadeSettings,
}

#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub(crate) struct ReportParams {
    pub sequence: String,
    pub price_per_core_hour: Option<f64>,
    /// Shot names and their Facades, in the order of the upstream metrics tasks.
    pub shots: Vec<ReportShot>,
    pub facades: Vec<FacadeUse>,
    /// Production spp a sweep's points are projected to (empty: each shot's own).
    #[serde(default)]
    pub sweep_render_spp: Vec<crate::settings::Spp>,
    /// Each Facade's planned settings (a selected one reports the chosen instead).
    pub facade_settings: BTreeMap<String, FacadeSettings>,
}

#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub(crate) struct ReportShot {
    pub name: String,
    pub facade: Option<String>,
}

/// One task of the plan.
#[derive(Debug, Clone)]
pub struct Task {
    /// Readable identity, unique in a plan: `capture_tile/street/px/0,1`, `render/sh010/12/full`.
    pub id: String,
    /// Everything its key is the hash of.
    pub key_input: KeyInput,
    pub key: TaskKey,
    /// Indices of upstream tasks in [`Plan::tasks`].
    pub upstream: Vec<usize>,
    /// For reports: the shot or Facade this task belongs to.
    pub shot: Option<String>,
    pub facade: Option<String>,
    pub frame: Option<i64>,
}

/// Which shots a Facade serves, and why.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct FacadeUse {
    pub facade: String,
    pub at: [f64; 3],
    pub auto: bool,
    pub shots: Vec<String>,
    pub reasons: Vec<String>,
}

#[derive(Debug, Clone)]
pub struct Plan {
    /// In dependency order: every task comes after its upstream tasks.
    pub tasks: Vec<Task>,
    pub facades: Vec<FacadeUse>,
}

impl Plan {
    pub fn counts(&self) -> BTreeMap<TaskKind, usize> {
        let mut m = BTreeMap::new();
        for t in &self.tasks {
            *m.entry(t.key_input.kind).or_default() += 1;
        }
        m
    }
}

const RENDER_SEED: u64 = 0x5eed;

struct Builder {
    tasks: Vec<Task>,
    by_key: std::collections::HashMap<TaskKey, usize>,
}

impl Builder {
    fn add(
        &mut self,
        id: String,
        params: TaskParams,
        inputs: BTreeMap<InputRole, ContentHash>,
        upstream: Vec<usize>,
    ) -> usize {
        let mut keys: Vec<TaskKey> = upstream.iter().map(|&i| self.tasks[i].key).collect();
        keys.sort();
        let kind = params.kind();
        let key_input = KeyInput {
            kind,
            version: kind.version(),
            params,
            inputs,
            upstream: keys,
        };
        let key = key_input.key();
        // The same work twice (a static camera's first and last frame) is one task.
        if let Some(&i) = self.by_key.get(&key) {
            return i;
        }
        self.tasks.push(Task {
            id,
            key_input,
            key,
            upstream,
            shot: None,
            facade: None,
            frame: None,
        });
        self.by_key.insert(key, self.tasks.len() - 1);
        self.tasks.len() - 1
    }

    /// A shot's validation renders: per validated frame, the full-set reference and,
    /// with a Facade (its name and asset task), the Facade render. `variant` tells a sweep
    /// point's Facade renders apart in their ids. References have no Facade in their key,
    /// so every Facade and sweep point of a shot shares them.
    /// Also returns the frame of each distinct reference, in upstream order: frames that
    /// share a camera are one render, and the metrics label it with its first frame.
    fn validation_renders(
        &mut self,
        seq: &Sequence,
        shot: &crate::sequence::Shot,
        facade: Option<(&str, usize)>,
        variant: &str,
    ) -> (Vec<usize>, Vec<i64>) {
        let b = self;
        let mut renders = Vec::new();
        let mut frames = Vec::new();
        for &frame in &shot.validate.frames {
            let k = shot.camera.at(frame);
            let camera = CameraParams {
                position: k.position.to_array(),
                look_at: k.look_at.to_array(),
                up: shot.camera.up.to_array(),
                fov: k.fov,
                width: shot.validate.width,
                height: shot.validate.height,
            };
            let fg = (InputRole::Foreground, shot.foreground_hash);
            // Without a Facade there is no error to measure, only the cost: one round.
            let mut convergence = shot.validate.convergence();
            if facade.is_none() {
                convergence.max_spp = convergence.first_spp;
            }
            let p = RenderParams {
                variant: Variant::Full,
                mode: FacadeMode::Visible,
                camera: camera.clone(),
                convergence,
                measured: Measured::of(shot.mode),
                seed: RENDER_SEED,
            };
            let i = b.add(
                format!("validation_render/{}/{frame}/full", shot.name),
                TaskParams::ValidationRender(p),
                BTreeMap::from([(InputRole::Set, seq.set_hash), fg]),
                vec![],
            );
            b.tasks[i].shot = Some(shot.name.clone());
            b.tasks[i].frame = Some(frame);
            if !renders.contains(&i) {
                renders.push(i);
                frames.push(frame);
            }
            if let Some((name, asset)) = facade {
                let p = RenderParams {
                    variant: Variant::Facade,
                    mode: shot.mode,
                    camera,
                    convergence: shot.validate.convergence(),
                    measured: Measured::of(shot.mode),
                    seed: RENDER_SEED,
                };
                let suffix = if variant.is_empty() {
                    String::new()
                } else {
                    format!("/{variant}")
                };
                let i = b.add(
                    format!("validation_render/{}/{frame}/facade{suffix}", shot.name),
                    TaskParams::ValidationRender(p),
                    BTreeMap::from([fg]),
                    vec![asset],
                );
                b.tasks[i].shot = Some(shot.name.clone());
                b.tasks[i].facade.get_or_insert_with(|| name.to_string());
                b.tasks[i].frame = Some(frame);
                if !renders.contains(&i) {
                    renders.push(i);
                }
            }
        }
        (renders, frames)
    }

    /// A shot's production frames in chunks of `seq.frames.chunk`, with its Facade (name
    /// and asset task) or, without one, the full set.
    fn frame_chunks(
        &mut self,
        seq: &Sequence,
        shot: &crate::sequence::Shot,
        facade: Option<(&str, usize)>,
    ) -> Vec<usize> {
        let frames: Vec<i64> = (shot.first..=shot.last).collect();
        let fg = (InputRole::Foreground, shot.foreground_hash);
        let mut out = Vec::new();
        for chunk in frames.chunks(seq.frames.chunk.get() as usize) {
            let p = FrameChunkParams {
                variant: if facade.is_some() {
                    Variant::Facade
                } else {
                    Variant::Full
                },
                mode: shot.mode,
                slug: shot.slug.clone(),
                frames: chunk
                    .iter()
                    .map(|&f| {
                        let k = shot.camera.at(f);
                        (
                            f,
                            CameraParams {
                                position: k.position.to_array(),
                                look_at: k.look_at.to_array(),
                                up: shot.camera.up.to_array(),
                                fov: k.fov,
                                width: shot.production.width,
                                height: shot.production.height,
                            },
                        )
                    })
                    .collect(),
                spp: shot.production.spp,
                seed: RENDER_SEED,
            };
            let (inputs, upstream) = match facade {
                Some((_, asset)) => (BTreeMap::from([fg]), vec![asset]),
                None => (BTreeMap::from([(InputRole::Set, seq.set_hash), fg]), vec![]),
            };
            let i = self.add(
                format!(
                    "frame_chunk/{}/{}-{}",
                    shot.name,
                    chunk[0],
                    chunk[chunk.len() - 1]
                ),
                TaskParams::FrameChunk(p),
                inputs,
                upstream,
            );
            self.tasks[i].shot = Some(shot.name.clone());
            self.tasks[i].facade = facade.map(|(n, _)| n.to_string());
            out.push(i);
        }
        out
    }

    /// A Facade variant (a sweep point, a selection's candidate) built, validated on one
    /// shot against the shared references, and measured: returns its asset task and the
    /// metrics task. `role` tells the metrics tasks' ids apart.
    fn variant_metrics(
        &mut self,
        seq: &Sequence,
        shot: &crate::sequence::Shot,
        facade: &str,
        settings: &FacadeSettings,
        shared_by: u32,
        role: &str,
    ) -> (usize, usize) {
        let variant = format!("{facade}~{}", point_label(settings));
        let asset = self.facade(&variant, settings, seq);
        let (mut up, validated) =
            self.validation_renders(seq, shot, Some((&variant, asset)), &variant);
        up.push(asset);
        let p = MetricsParams::of(
            shot,
            validated,
            shared_by,
            Some(SweepMetrics {
                shot: shot.name.clone(),
                facade: facade.to_string(),
                settings: *settings,
            }),
        );
        let i = self.add(
            format!("shot_metrics/{}/{role}/{variant}", shot.name),
            TaskParams::ShotMetrics(p),
            BTreeMap::new(),
            up,
        );
        self.tasks[i].shot = Some(shot.name.clone());
        self.tasks[i].facade = Some(variant);
        (asset, i)
    }

    /// An automatic Facade's selection: every candidate built and validated on every
    /// shot it serves (metrics tasks as a sweep's), and the task that picks one and
    /// outputs its asset, which the shots then use as their Facade. Returns that task.
    fn select(&mut self, seq: &Sequence, def: &FacadeDef, u: &FacadeUse) -> usize {
        let shots: Vec<&crate::sequence::Shot> = seq
            .shots
            .iter()
            .filter(|s| u.shots.contains(&s.name))
            .collect();
        let cands = candidates(&def.settings, &shots);
        let mut up = Vec::new();
        for c in &cands {
            for shot in &shots {
                let (asset, metrics) = self.variant_metrics(
                    seq,
                    shot,
                    &def.name,
                    c,
                    u.shots.len() as u32,
                    "candidate",
                );
                if !up.contains(&asset) {
                    up.push(asset);
                }
                up.push(metrics);
            }
        }
        let p = SelectParams {
            facade: def.name.clone(),
            candidates: cands,
            shots: u.shots.clone(),
        };
        let i = self.add(
            format!("facade_select/{}", def.name),
            TaskParams::FacadeSelect(p),
            BTreeMap::new(),
            up,
        );
        self.tasks[i].facade = Some(def.name.clone());
        i
    }

    /// The tasks that build one Facade (capture tiles, faces, meshes, asset); returns the
    /// asset task. Tasks another Facade already has (same key) are shared.
    fn facade(&mut self, name: &str, settings: &FacadeSettings, seq: &Sequence) -> usize {
        let b = self;
        let set_input = || BTreeMap::from([(InputRole::Set, seq.set_hash)]);
        let c = settings.capture;
        let mut assembled = Vec::new();
        for face in Face::ALL {
            let mut tiles = Vec::new();
            for ty in 0..c.tiles {
                for tx in 0..c.tiles {
                    let p = CaptureTileParams {
                        capture: c,
                        face,
                        tx,
                        ty,
                    };
                    let i = b.add(
                        format!("capture_tile/{}/{}/{tx},{ty}", name, face.name()),
                        TaskParams::CaptureTile(p),
                        set_input(),
                        vec![],
                    );
                    b.tasks[i].facade.get_or_insert_with(|| name.to_string());
                    tiles.push(i);
                }
            }
            let p = FaceParams {
                face,
                resolution: c.resolution,
                tiles: c.tiles,
            };
            let i = b.add(
                format!("assemble_face/{}/{}", name, face.name()),
                TaskParams::AssembleFace(p),
                BTreeMap::new(),
                tiles,
            );
            b.tasks[i].facade.get_or_insert_with(|| name.to_string());
            assembled.push(i);
        }
        let mut meshes = Vec::new();
        for face in Face::ALL {
            // Every face's mesh reads all six faces: the default sky distance comes from
            // the farthest depth of the whole capture.
            let p = MeshParams {
                face,
                mesh: settings.mesh,
            };
            let i = b.add(
                format!("mesh_face/{}/{}", name, face.name()),
                TaskParams::MeshFace(p),
                BTreeMap::new(),
                assembled.clone(),
            );
            b.tasks[i].facade.get_or_insert_with(|| name.to_string());
            meshes.push(i);
        }
        let p = AssetParams {
            settings: *settings,
        };
        let mut up = assembled.clone();
        up.extend(meshes);
        let i = b.add(
            format!("facade_asset/{}", name),
            TaskParams::FacadeAsset(p),
            BTreeMap::new(),
            up,
        );
        b.tasks[i].facade.get_or_insert_with(|| name.to_string());
        i
    }
}

/// A sweep point's settings in a task id: what differs between points.
fn point_label(s: &FacadeSettings) -> String {
    format!(
        "res={},spp={},mesh={},{}",
        s.capture.resolution, s.capture.spp, s.mesh.mode, s.mesh.discontinuity
    )
}

pub fn plan(seq: &Sequence) -> Plan {
    let uses = reuse::assign(seq);
    let mut b = Builder {
        tasks: Vec::new(),
        by_key: Default::default(),
    };
    let mut asset_of: BTreeMap<String, (usize, &FacadeDef)> = BTreeMap::new();
    for (def, u) in &uses {
        let i = if u.auto && seq.select_facades {
            b.select(seq, def, u)
        } else {
            b.facade(&def.name, &def.settings, seq)
        };
        asset_of.insert(def.name.clone(), (i, def));
    }

    let facade_of_shot: BTreeMap<&str, &str> = uses
        .iter()
        .flat_map(|(d, u)| u.shots.iter().map(move |s| (s.as_str(), d.name.as_str())))
        .collect();
    let shared_by: BTreeMap<&str, u32> = uses
        .iter()
        .map(|(d, u)| (d.name.as_str(), u.shots.len() as u32))
        .collect();
    let mut metrics = Vec::new();
    for shot in &seq.shots {
        let facade = facade_of_shot.get(shot.name.as_str()).copied();
        let (mut up, validated) =
            b.validation_renders(seq, shot, facade.map(|f| (f, asset_of[f].0)), "");
        if let Some(name) = facade {
            up.push(asset_of[name].0);
        }
        if seq.frames.render {
            up.extend(b.frame_chunks(seq, shot, facade.map(|f| (f, asset_of[f].0))));
        }
        let p = MetricsParams::of(shot, validated, facade.map_or(0, |f| shared_by[f]), None);
        let i = b.add(
            format!("shot_metrics/{}", shot.name),
            TaskParams::ShotMetrics(p),
            BTreeMap::new(),
            up,
        );
        b.tasks[i].shot = Some(shot.name.clone());
        b.tasks[i].facade = facade.map(String::from);
        metrics.push(i);
    }
    // A sweep: each point's Facade variant built (tasks it shares with the Facade or
    // another point are one task) and validated against the same references.
    if let Some(sweep) = &seq.sweep {
        for shot in &seq.shots {
            let swept = sweep.shots.is_empty() || sweep.shots.contains(&shot.name);
            let Some(&name) = facade_of_shot.get(shot.name.as_str()).filter(|_| swept) else {
                continue;
            };
            let (_, def) = asset_of[name];
            for point in &sweep.points {
                let settings = point.apply(&def.settings);
                let (_, i) =
                    b.variant_metrics(seq, shot, name, &settings, shared_by[name], "sweep");
                if !metrics.contains(&i) {
                    metrics.push(i);
                }
            }
        }
    }
    let facades: Vec<FacadeUse> = uses.iter().map(|(_, u)| u.clone()).collect();
    let shots = seq
        .shots
        .iter()
        .map(|s| ReportShot {
            name: s.name.clone(),
            facade: facade_of_shot.get(s.name.as_str()).map(|f| f.to_string()),
        })
        .collect();
    let p = ReportParams {
        sequence: seq.name.clone(),
        price_per_core_hour: seq.run.price_per_core_hour,
        shots,
        facades: facades.clone(),
        sweep_render_spp: seq
            .sweep
            .as_ref()
            .map_or(Vec::new(), |s| s.render_spp.clone()),
        facade_settings: uses
            .iter()
            .map(|(d, _)| (d.name.clone(), d.settings))
            .collect(),
    };
    b.add(
        format!("report/{}", seq.name),
        TaskParams::Report(p),
        BTreeMap::new(),
        metrics,
    );
    Plan {
        tasks: b.tasks,
        facades,
    }
}
