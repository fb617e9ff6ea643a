//! What each kind of task does: read its upstream entries' outputs, call the library
//! (capture, meshing, asset, render, metrics), write its outputs into `out`. The same
//! code runs under the local scheduler and under `facade task run KEY`.
//!
//! Here: what every task sees ([`TaskInput`], [`Outcome`]), [`execute`], the helpers
//! the tasks share, and the Facade and render tasks; beside it, one file per other kind
//! (`shot_metrics.rs`, `report.rs`). The tasks read and write files; what they compute
//! comes from the library (`report` computes from pixels and figures only).

mod report;
mod shot_metrics;

use crate::asset::{self, AssetContent, FaceCapture, FaceMesh, Manifest};
use crate::cache::{Cache, EntryManifest};
use crate::cubemap::Face;
use crate::error::{Error, Result};
use crate::error::{IoContext, IoOp};
use crate::exr_io::{self, ChannelSamples, OutChannel, Window};
use crate::facade::bake::{depth_range, sky_distance};
use crate::facade::capture::{self, FaceTile, Rig};
use crate::facade::mesh;
use crate::plan::{
    AssetParams, CaptureTileParams, FaceParams, MeshParams, RenderParams, TaskKind, Variant,
};
use crate::render::{self, Prepared, Rect, RenderSettings};
use crate::scene::{Camera, FacadeInstance, FovAxis, Scene};
use crate::sequence::Sequence;
use crate::settings::Spp;
use glam::DVec3;
use serde::{Deserialize, Serialize};
use std::path::Path;
use std::sync::Arc;

/// One upstream task as seen by a running task.
pub struct Upstream {
    pub kind: TaskKind,
    pub manifest: EntryManifest,
    pub params: serde_json::Value,
}

pub struct TaskInput<'a> {
    pub seq: &'a Sequence,
    pub kind: TaskKind,
    pub params: &'a serde_json::Value,
    /// Content hashes the task reads, by role (as in its key).
    pub inputs: &'a std::collections::BTreeMap<String, crate::hash::ContentHash>,
    pub upstream: Vec<Upstream>,
    /// Every task this one depends on, directly or not (for costs).
    pub transitive: Vec<EntryManifest>,
    pub cache: &'a Cache,
    pub out: &'a Path,
    pub threads: usize,
}

#[derive(Debug, Default, Clone)]
pub struct Outcome {
    pub rays: u64,
    pub memory_bytes: u64,
    /// CPU seconds of helper threads (render pools), on top of the worker thread's own.
    pub pool_cpu_seconds: f64,
    pub log: String,
}

fn params<T: for<'de> Deserialize<'de>>(v: &serde_json::Value) -> Result<T> {
    serde_json::from_value(v.clone()).map_err(|e| Error::Internal(format!("task parameters: {e}")))
}

fn out_err(p: &Path) -> impl Fn(std::io::Error) -> Error + '_ {
    move |e| Error::output(p, e)
}

fn write_rgbaz(path: &Path, window: Window, rgba: &[[f32; 4]], z: &[f32]) -> Result<()> {
    exr_io::write_rgbaz(path, window, rgba, z).map_err(out_err(path))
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
    .map_err(out_err(path))
}

fn read_exr(path: &Path) -> Result<exr_io::ExrImage> {
    exr_io::read(path).map_err(|m| Error::Internal(format!("{}: {m}", path.display())))
}

fn rgbaz(img: &exr_io::ExrImage) -> Result<(Vec<[f32; 4]>, Vec<f32>)> {
    let get = |n: &str| {
        img.channel(n)
            .ok_or_else(|| Error::Internal(format!("missing channel {n}")))
    };
    let (r, g, b, a, z) = (get("R")?, get("G")?, get("B")?, get("A")?, get("Z")?);
    Ok((
        (0..r.len()).map(|i| [r[i], g[i], b[i], a[i]]).collect(),
        z.to_vec(),
    ))
}

fn read_face(cache: &Cache, u: &Upstream, face: Face, resolution: u32) -> Result<FaceCapture> {
    let img = read_exr(&cache.output(&u.manifest.key, "face.exr"))?;
    let (rgba, z) = rgbaz(&img)?;
    let corners = read_exr(&cache.output(&u.manifest.key, "corners.exr"))?;
    Ok(FaceCapture {
        face,
        resolution,
        rgba,
        z,
        corners: corners.channel("Z").unwrap_or_default().to_vec(),
    })
}

#[derive(Serialize, Deserialize)]
struct MeshSummary {
    face: String,
    sky_distance: f64,
    discontinuities: usize,
    error: mesh::MeshError,
}

/// Runs one task.
pub fn execute(t: &TaskInput) -> Result<Outcome> {
    match t.kind {
        TaskKind::CaptureTile => capture_tile(t),
        TaskKind::AssembleFace => assemble_face(t),
        TaskKind::MeshFace => mesh_face(t),
        TaskKind::FacadeAsset => facade_asset(t),
        TaskKind::ValidationRender => validation_render(t),
        TaskKind::ShotMetrics => shot_metrics::run(t),
        TaskKind::Report => report::run(t),
    }
}

fn capture_tile(t: &TaskInput) -> Result<Outcome> {
    let p: CaptureTileParams = params(t.params)?;
    let res = p.capture.resolution;
    let mut rig = Rig::new(&t.seq.set, p.capture)?;
    let (tile, stats) = rig.capture_tile(p.face, p.tx, p.ty, t.threads)?;
    let r = tile.rect;
    write_rgbaz(
        &t.out.join("tile.exr"),
        Window {
            x: r.x,
            y: r.y,
            width: r.width,
            height: r.height,
            full_width: res,
            full_height: res,
        },
        &tile.rgba,
        &tile.z,
    )?;
    write_z(
        &t.out.join("corners.exr"),
        Window {
            x: r.x,
            y: r.y,
            width: r.width + 1,
            height: r.height + 1,
            full_width: res + 1,
            full_height: res + 1,
        },
        &tile.corners,
    )?;
    Ok(Outcome {
        rays: stats.total_rays() + tile.corners.len() as u64,
        memory_bytes: stats.bvh_memory_bytes + stats.texture_memory_bytes,
        pool_cpu_seconds: stats.cpu_seconds,
        log: format!("{stats}"),
    })
}

fn assemble_face(t: &TaskInput) -> Result<Outcome> {
    let p: FaceParams = params(t.params)?;
    let face = p.face;
    let mut tiles = Vec::new();
    for u in &t.upstream {
        let img = read_exr(&t.cache.output(&u.manifest.key, "tile.exr"))?;
        let (rgba, z) = rgbaz(&img)?;
        let corners = read_exr(&t.cache.output(&u.manifest.key, "corners.exr"))?;
        let rect = Rect {
            x: img.x as u32,
            y: img.y as u32,
            width: img.width as u32,
            height: img.height as u32,
        };
        tiles.push(FaceTile {
            face,
            rect,
            rgba,
            z,
            corners: corners.channel("Z").unwrap_or_default().to_vec(),
        });
    }
    let f = capture::assemble(face, p.resolution, &tiles)?;
    let full = |n: u32| Window {
        x: 0,
        y: 0,
        width: n,
        height: n,
        full_width: n,
        full_height: n,
    };
    write_rgbaz(&t.out.join("face.exr"), full(p.resolution), &f.rgba, &f.z)?;
    write_z(
        &t.out.join("corners.exr"),
        full(p.resolution + 1),
        &f.corners,
    )?;
    Ok(Outcome {
        log: format!("assembled {} tiles of face {}", tiles.len(), p.face),
        ..Default::default()
    })
}

fn six_faces(t: &TaskInput, resolution: u32) -> Result<Vec<FaceCapture>> {
    let mut faces = Vec::new();
    for u in t
        .upstream
        .iter()
        .filter(|u| u.kind == TaskKind::AssembleFace)
    {
        let fp: FaceParams = params(&u.params)?;
        faces.push(read_face(t.cache, u, fp.face, resolution)?);
    }
    faces.sort_by_key(|f| f.face);
    if faces.len() != 6 {
        return Err(Error::Internal(format!(
            "expected the 6 assembled faces upstream, found {}",
            faces.len()
        )));
    }
    Ok(faces)
}

fn mesh_face(t: &TaskInput) -> Result<Outcome> {
    let p: MeshParams = params(t.params)?;
    let first: FaceParams = params(&t.upstream[0].params)?;
    let faces = six_faces(t, first.resolution)?;
    let sky = sky_distance(None, depth_range(&faces));
    let c = &faces[p.face.index()];
    let (m, stats) = mesh::mesh_face(c, &p.mesh, sky)?;
    let error = mesh::depth_error(&m, c, sky);
    std::fs::write(
        t.out.join("mesh.bin"),
        asset::write_binary(DVec3::ZERO, first.resolution, std::slice::from_ref(&m)),
    )
    .map_err(out_err(t.out))?;
    let summary = MeshSummary {
        face: p.face.name().into(),
        sky_distance: sky,
        discontinuities: stats.discontinuities,
        error,
    };
    std::fs::write(
        t.out.join("mesh.json"),
        serde_json::to_vec_pretty(&summary).unwrap(),
    )
    .map_err(out_err(t.out))?;
    Ok(Outcome {
        log: format!(
            "face {}: {} triangles, max depth error {:.3e}",
            p.face,
            m.triangles.len(),
            error.max_relative
        ),
        ..Default::default()
    })
}

fn facade_asset(t: &TaskInput) -> Result<Outcome> {
    let p: AssetParams = params(t.params)?;
    let faces = six_faces(t, p.settings.capture.resolution)?;
    let mut meshes: Vec<(FaceMesh, MeshSummary)> = Vec::new();
    for u in t.upstream.iter().filter(|u| u.kind == TaskKind::MeshFace) {
        let (_, _, mut m) = asset::read_binary(&t.cache.output(&u.manifest.key, "mesh.bin"))?;
        let path = t.cache.output(&u.manifest.key, "mesh.json");
        let s: MeshSummary = serde_json::from_slice(&std::fs::read(&path).io(IoOp::Read, &path)?)
            .map_err(|e| Error::Internal(format!("{}: {e}", path.display())))?;
        let fm = m
            .pop()
            .ok_or_else(|| Error::Internal("empty mesh".into()))?;
        meshes.push((fm, s));
    }
    meshes.sort_by_key(|(m, _)| m.face);
    let sky = meshes.first().map_or(1.0, |(_, s)| s.sky_distance);
    let build_cpu: f64 = t.transitive.iter().map(|m| m.cpu_seconds).sum();
    let rays: u64 = t.transitive.iter().map(|m| m.rays).sum();
    let summaries = meshes
        .iter()
        .map(|(m, s)| {
            let stats = mesh::MeshStats {
                discontinuities: s.discontinuities,
            };
            mesh::face_summary(m, stats, s.error)
        })
        .collect();
    let manifest = Manifest::new(&p.settings, sky, depth_range(&faces), summaries, rays);
    let ms: Vec<FaceMesh> = meshes.into_iter().map(|(m, _)| m).collect();
    let written = asset::write_asset(
        &t.out.join("asset"),
        AssetContent {
            captures: &faces,
            meshes: &ms,
            manifest,
        },
    )?;
    Ok(Outcome {
        log: format!(
            "{} triangles, build {:.2} CPU s over {} tasks",
            written.triangles,
            build_cpu,
            t.transitive.len()
        ),
        ..Default::default()
    })
}

/// The camera of a validation render.
pub fn camera_of(p: &RenderParams) -> Result<Camera> {
    let c = &p.camera;
    let (pos, look, up) = (
        DVec3::from_array(c.position),
        DVec3::from_array(c.look_at),
        DVec3::from_array(c.up),
    );
    let forward = (look - pos).normalize();
    let left = up.cross(forward).normalize();
    Ok(Camera {
        name: "shot".into(),
        position: pos,
        left,
        up: forward.cross(left),
        forward,
        fov_degrees: c.fov,
        fov_axis: FovAxis::X,
        width: c.width,
        height: c.height,
        near: 1e-3,
        far: 1e7,
    })
}

/// The scene a validation render draws: the set or the Facade, plus the foreground.
pub fn render_scene(t: &TaskInput, p: &RenderParams, foreground: &Scene) -> Result<Scene> {
    Ok(match p.variant {
        Variant::Full => t.seq.set.with_objects_of(foreground),
        Variant::Facade => {
            let u = t
                .upstream
                .iter()
                .find(|u| u.kind == TaskKind::FacadeAsset)
                .ok_or_else(|| Error::Internal("no Facade upstream".into()))?;
            let a = asset::read_asset(&t.cache.output(&u.manifest.key, "asset"))?;
            let mut s = foreground.clone();
            s.facade = Some(FacadeInstance {
                asset: Arc::new(a),
                mode: p.mode,
            });
            s
        }
    })
}

fn validation_render(t: &TaskInput) -> Result<Outcome> {
    let p: RenderParams = params(t.params)?;
    let want = t.inputs.get("foreground");
    let shot = t
        .seq
        .shots
        .iter()
        .find(|s| Some(&s.foreground_hash) == want)
        .ok_or_else(|| {
            Error::Internal("no shot of the sequence has this foreground any more".into())
        })?;
    let scene = render_scene(t, &p, &shot.foreground)?;
    let prepared = Prepared::at(&scene, camera_of(&p)?);
    // Two independent half-sample renders: their mean is the image, their difference
    // estimates its Monte Carlo noise (so the report can separate the Facade's bias).
    let spp = Spp::new(p.spp)
        .ok_or_else(|| Error::Internal("a validation render of 0 samples per pixel".into()))?;
    let spp_a = Spp::new(p.spp.div_ceil(2)).expect("spp >= 1");
    let spp_b = Spp::new(p.spp - spp_a.get());
    let half = |spp: Spp, seed: u64| {
        render::render(
            &prepared,
            &RenderSettings {
                spp,
                seed,
                threads: t.threads,
                ..Default::default()
            },
        )
    };
    let (a, mut stats) = half(spp_a, p.seed)?;
    let mut image = render::Image {
        window: a.window,
        rgba: a.rgba.clone(),
        z: a.z.clone(),
        albedo: None,
        normal: None,
    };
    if let Some(spp_b) = spp_b {
        let (b, sb) = half(spp_b, p.seed ^ 0x9e37_79b9_7f4a_7c15)?;
        let (wa, wb) = (
            spp_a.get() as f32 / p.spp as f32,
            spp_b.get() as f32 / p.spp as f32,
        );
        for (m, q) in image.rgba.iter_mut().zip(&b.rgba) {
            for c in 0..4 {
                m[c] = m[c] * wa + q[c] * wb;
            }
        }
        write_rgbaz(&t.out.join("half_b.exr"), b.window, &b.rgba, &b.z)?;
        stats.samples += sb.samples;
        stats.camera_rays += sb.camera_rays;
        stats.extension_rays += sb.extension_rays;
        stats.shadow_rays += sb.shadow_rays;
        stats.depth_rays += sb.depth_rays;
        stats.wall_seconds += sb.wall_seconds;
        stats.cpu_seconds += sb.cpu_seconds;
        stats.nonfinite_samples_dropped += sb.nonfinite_samples_dropped;
        stats.spp = spp;
    }
    write_rgbaz(&t.out.join("half_a.exr"), a.window, &a.rgba, &a.z)?;
    render::write_exr(&image, &t.out.join("image.exr"), false)?;
    std::fs::write(
        t.out.join("stats.json"),
        serde_json::to_vec_pretty(&stats).unwrap(),
    )
    .map_err(out_err(t.out))?;
    Ok(Outcome {
        rays: stats.total_rays(),
        memory_bytes: stats.bvh_memory_bytes + stats.texture_memory_bytes,
        pool_cpu_seconds: stats.cpu_seconds,
        log: format!("{stats}"),
    })
}
