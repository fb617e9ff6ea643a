//! One Facade, start to finish: capture the six faces tile by tile, mesh them, write the
//! asset. The orchestrator will run the same steps as separate tasks (a tile, a face's
//! assembly, a face's mesh, the asset); this is their composition for `facade bake`.

use super::capture::{CaptureSettings, Rig};
use super::mesh::{self, Discontinuity, MeshMode, MeshSettings};
use crate::asset::{self, AssetContent, FaceCapture, Manifest};
use crate::cubemap::Face;
use crate::error::Result;
use crate::scene::Scene;
use std::path::Path;
use std::time::Instant;

#[derive(Debug, Clone)]
pub struct BakeSettings {
    pub capture: CaptureSettings,
    pub mode: MeshMode,
    pub discontinuity: Discontinuity,
    /// Where sky vertices go; default `SKY_FACTOR` x the farthest captured depth.
    pub sky_distance: Option<f64>,
    pub threads: usize,
}

/// Default sky distance as a multiple of the farthest finite captured depth.
pub const SKY_FACTOR: f64 = 10.0;

/// Nearest and farthest finite corner depth over the faces.
pub fn depth_range(captures: &[FaceCapture]) -> Option<[f64; 2]> {
    let mut r: Option<[f64; 2]> = None;
    for z in captures
        .iter()
        .flat_map(|c| c.corners.iter())
        .filter(|z| z.is_finite())
    {
        let z = *z as f64;
        r = Some(match r {
            None => [z, z],
            Some([lo, hi]) => [lo.min(z), hi.max(z)],
        });
    }
    r
}

/// The sky distance a bake uses.
pub fn sky_distance(explicit: Option<f64>, range: Option<[f64; 2]>) -> f64 {
    explicit
        .unwrap_or_else(|| range.map_or(1e3, |[_, far]| (far * SKY_FACTOR).max(f64::MIN_POSITIVE)))
}

/// Bakes `set` into the asset directory `out`. `on_tile` is called after each tile.
pub fn bake(
    set: &Scene,
    settings: &BakeSettings,
    out: &Path,
    on_tile: &dyn Fn(Face, u32, u32),
) -> Result<Manifest> {
    let start = Instant::now();
    mesh::check_settings(
        &MeshSettings {
            mode: settings.mode,
            discontinuity: settings.discontinuity,
            sky_distance: settings.sky_distance.unwrap_or(1.0),
        },
        settings.capture.resolution,
    )?;
    let mut rig = Rig::new(set, settings.capture.clone())?;
    let t = settings.capture.tiles;
    let mut captures = Vec::new();
    let mut rays = 0;
    for face in Face::ALL {
        let mut tiles = Vec::new();
        for ty in 0..t {
            for tx in 0..t {
                let (tile, stats) = rig.capture_tile(face, tx, ty, settings.threads)?;
                rays += stats.total_rays() + tile.corners.len() as u64;
                tiles.push(tile);
                on_tile(face, tx, ty);
            }
        }
        captures.push(super::capture::assemble(
            face,
            settings.capture.resolution,
            &tiles,
        )?);
    }
    let range = depth_range(&captures);
    let ms = MeshSettings {
        mode: settings.mode,
        discontinuity: settings.discontinuity,
        sky_distance: sky_distance(settings.sky_distance, range),
    };
    let mut meshes = Vec::new();
    let mut faces = Vec::new();
    for c in &captures {
        let (m, stats) = mesh::mesh_face(c, &ms)?;
        let err = mesh::depth_error(&m, c, ms.sky_distance);
        faces.push(mesh::face_summary(&m, stats, err));
        meshes.push(m);
    }
    let s = &settings.capture;
    let manifest = Manifest {
        format: "facade-asset".into(),
        version: 1,
        capture_point: s.at.to_array(),
        resolution: s.resolution,
        tiles: s.tiles,
        spp: s.spp,
        seed: s.seed,
        max_depth: s.max_depth,
        mesh: settings.mode.to_string(),
        discontinuity: format!("{:?}", settings.discontinuity).to_lowercase(),
        sky_distance: ms.sky_distance,
        triangles: meshes.iter().map(|m| m.triangles.len()).sum(),
        depth_range: range,
        faces,
        bake_seconds: start.elapsed().as_secs_f64(),
        rays,
        files: Default::default(),
    };
    Ok(asset::write_asset(
        out,
        AssetContent {
            captures: &captures,
            meshes: &meshes,
            manifest,
        },
    )?)
}
