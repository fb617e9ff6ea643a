//! One Facade, start to finish: capture the six faces tile by tile, mesh them, write the
//! asset. The orchestrator runs the same steps as separate tasks (a tile, a face's
//! assembly, a face's mesh, the asset; `exec::tasks`); this is their composition for
//! `facade bake`.

use super::FacadeError;
use super::capture::{self, Rig};
use super::mesh;
use crate::asset::{self, AssetContent, FaceCapture, Manifest};
use crate::cpu_time::thread_cpu_seconds;
use crate::cubemap::Face;
use crate::scene::Scene;
use crate::settings::FacadeSettings;
use std::path::Path;
use std::time::Instant;

#[derive(Debug, Clone)]
pub struct BakeSettings {
    /// How the Facade is captured and meshed: what its manifest records.
    pub facade: FacadeSettings,
    /// Render threads (0: all cores).
    pub threads: usize,
}

/// What a bake wrote, and what it cost (which the asset itself does not record: its bytes
/// depend on its settings and the set only).
#[derive(Debug, Clone)]
pub struct Baked {
    pub manifest: Manifest,
    pub wall_seconds: f64,
    /// CPU time of the calling thread and of the render threads.
    pub cpu_seconds: f64,
}

/// Default sky distance as a multiple of the farthest finite captured depth.
pub(crate) const SKY_FACTOR: f64 = 10.0;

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
) -> Result<Baked, FacadeError> {
    let wall = Instant::now();
    let cpu = thread_cpu_seconds();
    let mut pool_cpu = 0.0;
    settings.facade.check()?;
    let c = settings.facade.capture;
    let mut rig = Rig::new(set, c)?;
    let mut captures = Vec::new();
    let mut rays = 0;
    for face in Face::ALL {
        let mut tiles = Vec::new();
        for ty in 0..c.tiles {
            for tx in 0..c.tiles {
                let (tile, stats) = rig.capture_tile(face, tx, ty, settings.threads)?;
                rays += stats.total_rays() + tile.corners.len() as u64 * capture::RAYS_PER_CORNER;
                pool_cpu += stats.cpu_seconds;
                tiles.push(tile);
                on_tile(face, tx, ty);
            }
        }
        captures.push(capture::assemble(face, c.resolution, &tiles)?);
    }
    let range = depth_range(&captures);
    let sky = sky_distance(settings.facade.mesh.sky_distance, range);
    let mut meshes = Vec::new();
    let mut faces = Vec::new();
    for c in &captures {
        let (m, stats) = mesh::mesh_face(c, &settings.facade.mesh, sky)?;
        let err = mesh::depth_error(&m, c, sky);
        faces.push(mesh::face_summary(&m, stats, err));
        meshes.push(m);
    }
    let manifest = asset::write_asset(
        out,
        AssetContent {
            captures: &captures,
            meshes: &meshes,
            manifest: Manifest::new(&settings.facade, sky, range, faces, rays),
        },
    )?;
    Ok(Baked {
        manifest,
        wall_seconds: wall.elapsed().as_secs_f64(),
        cpu_seconds: thread_cpu_seconds() - cpu + pool_cpu,
    })
}
