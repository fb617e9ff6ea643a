//! What each kind of task does: read its upstream entries' outputs, call the library
//! (capture, meshing, asset, render, metrics), write its outputs into `out`. The same
//! code runs under the local scheduler and under `facade task run KEY`.
//!
//! Here: what every task sees ([`TaskInput`], [`Outcome`]), how it fails ([`TaskError`]),
//! [`execute`] and the file helpers the tasks share; beside it, one file per task kind.
//! The tasks read and write files; what they compute comes from the library (`facade`
//! captures and meshes, `render` renders, `report` computes from pixels and figures).

mod assemble_face;
mod capture_tile;
mod facade_asset;
pub(crate) mod facade_select;
pub(crate) mod frame_chunk;
mod mesh_face;
mod report;
mod shot_metrics;
mod validation_render;

use crate::asset::{AssetError, FaceCapture, FaceSummary};
use crate::cache::{Cache, CacheError, EntryManifest};
use crate::cubemap::Face;
use crate::error::{Culprit, IoContext, IoError, IoOp};
use crate::exr_io::{self, ChannelSamples, OutChannel, Window};
use crate::facade::FacadeError;
use crate::hash::ContentHash;
use crate::plan::{InputRole, TaskKind, TaskParams};
use crate::render::RenderError;
use crate::render::geometry::Geometry;
use crate::scene::Scene;
use glam::DVec3;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// One upstream task as seen by a running task.
pub(crate) struct Upstream {
    pub kind: TaskKind,
    pub manifest: EntryManifest,
    pub params: TaskParams,
}

/// The scenes tasks render, read from the cache once per process and shared by its
/// tasks (a local run seeds it with the sequence's own, so reads nothing).
#[derive(Default)]
pub(crate) struct Scenes {
    memo: std::sync::Mutex<std::collections::HashMap<ContentHash, Arc<Scene>>>,
    geometry: GeometryMemo,
}

/// The last few geometries built, by scene, origin and sharing group, so that the tasks
/// of one process that render one scene from one point for one purpose build its BVH
/// once: the tiles of one capture (the demo street's BVH took 1.8 s to build for a tile's
/// 0.16 s render; the main job's 96 tiles spent 85% of its time building it).
///
/// The group keeps costs honest: a Facade's build cost is its tasks' CPU time, so the
/// tiles of one capture share a build (which one of them pays it does not change their
/// sum), but two captures of one set from one point (a sweep's variants) do not, or
/// whichever ran first would be charged for both.
///
/// Bounded, in entries and in bytes, because it holds what it keeps for the rest of the
/// process: a production set's geometry is hundreds of MiB to GiB, and one larger than
/// the budget is not kept at all (each tile builds its own, as before). A process runs
/// tasks roughly in plan order, so the tiles of one capture come together. An entry
/// evicted early is built again: slower, never wrong.
#[derive(Default)]
struct GeometryMemo {
    /// Most recently used last. A slot is filled once; a second task asking for it while
    /// the first builds waits for that build.
    entries: std::sync::Mutex<Vec<(GeometryKey, GeometrySlot)>>,
}

/// A memo entry: empty until its first task has built it.
type GeometrySlot = Arc<std::sync::OnceLock<Arc<Geometry>>>;

/// A scene's content hash, the origin's bits, and the sharing group.
type GeometryKey = (ContentHash, [u64; 3], String);

/// Geometries the memo keeps (a task holds its own while it renders), and their bytes at
/// most (the demo street's is 187 MiB; a 1e7-triangle city's 1.5 GiB is not kept).
const GEOMETRY_MEMO_ENTRIES: usize = 2;
const GEOMETRY_MEMO_BYTES: usize = 1 << 30;

impl GeometryMemo {
    fn get(&self, hash: &ContentHash, group: &str, scene: &Scene, origin: DVec3) -> Arc<Geometry> {
        let key = (
            *hash,
            origin.to_array().map(f64::to_bits),
            group.to_string(),
        );
        let slot = {
            let mut entries = self.entries.lock().unwrap_or_else(|p| p.into_inner());
            let slot = match entries.iter().position(|(k, _)| *k == key) {
                Some(i) => entries.remove(i).1,
                None => Arc::default(),
            };
            entries.push((key, slot.clone()));
            if entries.len() > GEOMETRY_MEMO_ENTRIES {
                entries.remove(0);
            }
            slot
        };
        let geometry = slot
            .get_or_init(|| Arc::new(Geometry::build(scene, origin)))
            .clone();
        let mut entries = self.entries.lock().unwrap_or_else(|p| p.into_inner());
        let bytes = |s: &GeometrySlot| s.get().map_or(0, |g| g.memory_bytes());
        while entries.iter().map(|(_, s)| bytes(s)).sum::<usize>() > GEOMETRY_MEMO_BYTES {
            entries.remove(0);
        }
        geometry
    }
}

impl Scenes {
    /// Scenes already in memory, by their content hashes.
    pub(crate) fn seeded(scenes: impl IntoIterator<Item = (ContentHash, Arc<Scene>)>) -> Scenes {
        Scenes {
            memo: std::sync::Mutex::new(scenes.into_iter().collect()),
            geometry: GeometryMemo::default(),
        }
    }

    fn get(&self, cache: &Cache, hash: &ContentHash) -> Result<Arc<Scene>, CacheError> {
        // Held while loading: two tasks wanting the same scene load it once.
        let mut memo = self.memo.lock().unwrap_or_else(|p| p.into_inner());
        if let Some(s) = memo.get(hash) {
            return Ok(s.clone());
        }
        let s = Arc::new(cache.scene(hash)?);
        memo.insert(*hash, s.clone());
        Ok(s)
    }
}

pub(crate) struct TaskInput<'a> {
    pub scenes: &'a Scenes,
    pub kind: TaskKind,
    pub params: &'a TaskParams,
    /// Content hashes the task reads, by role (as in its key).
    pub inputs: &'a std::collections::BTreeMap<InputRole, ContentHash>,
    pub upstream: Vec<Upstream>,
    /// Every task this one depends on, directly or not (for costs).
    pub transitive: Vec<EntryManifest>,
    pub cache: &'a Cache,
    pub out: &'a Path,
    pub threads: usize,
}

impl TaskInput<'_> {
    /// The scene the task reads in `role` (its key holds the scene's content hash).
    fn scene(&self, role: InputRole) -> Result<Arc<Scene>> {
        Ok(self.scenes.get(self.cache, self.scene_hash(role)?)?)
    }

    /// The content hash of the scene the task reads in `role`.
    fn scene_hash(&self, role: InputRole) -> Result<&ContentHash> {
        self.inputs
            .get(&role)
            .ok_or_else(|| TaskError::Plan(format!("the task reads no {role} scene")))
    }

    /// For the scene the task reads in `role`: its geometry built at an origin
    /// (`Geometry::build(scene, origin)`), shared with the process's other tasks of the
    /// same `group` that ask for the same ([`GeometryMemo`]).
    fn shared_geometry<'t>(
        &'t self,
        role: InputRole,
        group: &'t str,
    ) -> Result<impl Fn(&Scene, DVec3) -> Arc<Geometry> + 't> {
        let hash = *self.scene_hash(role)?;
        Ok(move |scene: &Scene, origin| self.scenes.geometry.get(&hash, group, scene, origin))
    }
}

#[derive(Debug, Default, Clone)]
pub(crate) struct Outcome {
    pub rays: u64,
    pub memory_bytes: u64,
    /// CPU seconds of helper threads (render pools), on top of the worker thread's own.
    pub pool_cpu_seconds: f64,
    pub log: String,
    /// For the manifest: a measurement render's cost, split for projection.
    pub render_cost: Option<crate::render::RenderCost>,
}

/// Why a task failed. Every variant keeps what caused it.
#[derive(Debug, thiserror::Error)]
pub enum TaskError {
    #[error(transparent)]
    Params(#[from] crate::plan::WrongParams),
    /// An upstream output is not what this task expects (the plan and the task disagree,
    /// or the entry was written by another version).
    #[error("{}: {what}", path.display())]
    UpstreamOutput { path: PathBuf, what: String },
    #[error("{}: {source}", path.display())]
    UpstreamJson {
        path: PathBuf,
        #[source]
        source: serde_json::Error,
    },
    #[error("{}: cannot read the image: {source}", path.display())]
    UpstreamImage {
        path: PathBuf,
        #[source]
        source: exr::error::Error,
    },
    /// The plan gave the task inputs it can't use.
    #[error("{0}")]
    Plan(String),
    #[error(transparent)]
    Io(#[from] IoError),
    #[error(transparent)]
    Asset(#[from] AssetError),
    #[error(transparent)]
    Render(#[from] RenderError),
    #[error(transparent)]
    Facade(#[from] FacadeError),
    #[error(transparent)]
    Cache(#[from] CacheError),
    #[error(transparent)]
    Upstream(#[from] super::runner::UpstreamError),
    #[error("cannot encode a PNG: {0}")]
    Png(#[from] png::EncodingError),
    #[error("injected failure (FACADE_INJECT_FAILURE={0})")]
    Injected(String),
    #[error("the task panicked: {0}")]
    Panicked(String),
    #[error("interrupted (Ctrl-C)")]
    Interrupted,
}

impl TaskError {
    pub(crate) fn culprit(&self) -> Culprit {
        match self {
            // An asset a task reads is a cache entry, not a file the user named.
            TaskError::Asset(_) => Culprit::Machine,
            TaskError::Render(e) => e.culprit(),
            TaskError::Facade(e) => e.culprit(),
            TaskError::Cache(e) => e.culprit(),
            _ => Culprit::Machine,
        }
    }
}

pub(crate) type Result<T, E = TaskError> = std::result::Result<T, E>;

/// Runs one task.
pub(crate) fn execute(t: &TaskInput) -> Result<Outcome> {
    match t.kind {
        TaskKind::CaptureTile => capture_tile::run(t),
        TaskKind::AssembleFace => assemble_face::run(t),
        TaskKind::MeshFace => mesh_face::run(t),
        TaskKind::FacadeAsset => facade_asset::run(t),
        TaskKind::FacadeSelect => facade_select::run(t),
        TaskKind::ValidationRender => validation_render::run(t),
        TaskKind::FrameChunk => frame_chunk::run(t),
        TaskKind::ShotMetrics => shot_metrics::run(t),
        TaskKind::Report => report::run(t),
    }
}

fn write_file(path: &Path, bytes: &[u8]) -> Result<()> {
    if let Some(parent) = path.parent() {
        std::fs::create_dir_all(parent).io(IoOp::Create, parent)?;
    }
    crate::atomic::write_bytes_atomically(path, bytes).io(IoOp::Write, path)?;
    Ok(())
}

fn write_json<T: Serialize>(path: &Path, value: &T) -> Result<()> {
    write_file(
        path,
        &serde_json::to_vec_pretty(value).expect("task outputs serialise"),
    )
}

fn read_json<T: for<'de> Deserialize<'de>>(path: &Path) -> Result<T> {
    let bytes = std::fs::read(path).io(IoOp::Read, path)?;
    serde_json::from_slice(&bytes).map_err(|source| TaskError::UpstreamJson {
        path: path.to_path_buf(),
        source,
    })
}

fn write_rgbaz(path: &Path, window: Window, rgba: &[[f32; 4]], z: &[f32]) -> Result<()> {
    exr_io::write_rgbaz(path, window, rgba, z).io(IoOp::Write, path)?;
    Ok(())
}

fn write_z(path: &Path, window: Window, z: &[f32]) -> Result<()> {
    exr_io::write(
        path,
        window,
        vec![OutChannel {
            name: "Z".into(),
            samples: ChannelSamples::F32(z.to_vec()),
        }],
    )
    .io(IoOp::Write, path)?;
    Ok(())
}

/// The pixels a validation measures, as a one-channel EXR (`mask`: 1 measured, 0 not).
fn write_mask(path: &Path, window: Window, mask: &[bool]) -> Result<()> {
    exr_io::write(
        path,
        window,
        vec![OutChannel {
            name: "mask".into(),
            samples: ChannelSamples::F32(mask.iter().map(|&m| m as u8 as f32).collect()),
        }],
    )
    .io(IoOp::Write, path)?;
    Ok(())
}

fn read_mask(path: &Path) -> Result<Vec<bool>> {
    let img = read_exr(path)?;
    Ok(channel(&img, path, "mask")?
        .iter()
        .map(|&v| v > 0.5)
        .collect())
}

fn read_exr(path: &Path) -> Result<exr_io::ExrImage> {
    exr_io::read(path).map_err(|source| TaskError::UpstreamImage {
        path: path.to_path_buf(),
        source,
    })
}

fn channel<'i>(img: &'i exr_io::ExrImage, path: &Path, name: &str) -> Result<&'i [f32]> {
    img.channel(name).ok_or_else(|| TaskError::UpstreamOutput {
        path: path.to_path_buf(),
        what: format!("the image has no `{name}` channel"),
    })
}

/// An image's RGBA pixels.
fn read_rgba(path: &Path) -> Result<Vec<[f32; 4]>> {
    read_rgba_of(&read_exr(path)?, path)
}

/// An image's RGBA pixels and its Z channel.
fn read_rgbaz(path: &Path) -> Result<(exr_io::ExrImage, Vec<[f32; 4]>, Vec<f32>)> {
    let img = read_exr(path)?;
    let rgba = read_rgba_of(&img, path)?;
    let z = channel(&img, path, "Z")?.to_vec();
    Ok((img, rgba, z))
}

fn read_rgba_of(img: &exr_io::ExrImage, path: &Path) -> Result<Vec<[f32; 4]>> {
    let get = |n: &str| channel(img, path, n);
    let (r, g, b, a) = (get("R")?, get("G")?, get("B")?, get("A")?);
    Ok((0..r.len()).map(|i| [r[i], g[i], b[i], a[i]]).collect())
}

/// A corner-depth image's Z channel.
fn read_corners(path: &Path) -> Result<Vec<f32>> {
    let img = read_exr(path)?;
    Ok(channel(&img, path, "Z")?.to_vec())
}

fn read_face(cache: &Cache, u: &Upstream, face: Face, resolution: u32) -> Result<FaceCapture> {
    let (_, rgba, z) = read_rgbaz(&cache.output(&u.manifest.key, "face.exr"))?;
    let corners = read_corners(&cache.output(&u.manifest.key, "corners.exr"))?;
    Ok(FaceCapture {
        face,
        resolution,
        rgba,
        z,
        corners,
    })
}

/// The six assembled faces upstream, in face order.
fn six_faces(t: &TaskInput, resolution: u32) -> Result<Vec<FaceCapture>> {
    let mut faces = Vec::new();
    for u in t
        .upstream
        .iter()
        .filter(|u| u.kind == TaskKind::AssembleFace)
    {
        faces.push(read_face(t.cache, u, u.params.face()?.face, resolution)?);
    }
    faces.sort_by_key(|f| f.face);
    if faces.len() != 6 {
        return Err(TaskError::Plan(format!(
            "expected the 6 assembled faces upstream, found {}",
            faces.len()
        )));
    }
    Ok(faces)
}

/// What a mesh_face task records beside its mesh: the face's line of the asset's
/// manifest and the sky distance it meshed with.
#[derive(Serialize, Deserialize)]
struct MeshSummary {
    sky_distance: f64,
    face: FaceSummary,
}

#[cfg(test)]
mod tests {
    use super::*;

    /// One build per (scene, origin, group): asked again, the memo gives the same
    /// geometry; another group, origin or scene gets its own build; the oldest of more
    /// than it keeps is built again.
    #[test]
    fn geometry_memo_shares_one_build_per_scene_origin_and_group() {
        let scene = crate::scene::load_file(std::path::Path::new(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/examples/cornell-box/scene.yaml"
        )))
        .unwrap();
        let memo = GeometryMemo::default();
        let hash = |s: &str| {
            let mut h = crate::hash::Canonical::default();
            h.tag(s);
            h.finish()
        };
        let (h1, h2) = (hash("one"), hash("two"));
        let at = DVec3::new(0.0, 1.0, 3.0);
        let first = memo.get(&h1, "a", &scene, at);
        assert!(Arc::ptr_eq(&first, &memo.get(&h1, "a", &scene, at)));
        assert_eq!(first.origin, at);
        let others = [
            memo.get(&h1, "b", &scene, at),
            memo.get(&h2, "a", &scene, at),
            memo.get(&h1, "a", &scene, at + DVec3::X),
        ];
        for o in &others {
            assert!(!Arc::ptr_eq(&first, o));
        }
        // Three other keys since: the first was evicted and is built anew.
        assert!(!Arc::ptr_eq(&first, &memo.get(&h1, "a", &scene, at)));
        assert_eq!(first.triangle_count(), others[0].triangle_count());
    }
}
