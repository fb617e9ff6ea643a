//! capture_tile: one tile of one face of a Facade's capture (radiance, alpha, axis depth,
//! and the depth at its pixel corners). Reads the set; writes `tile.exr`, `corners.exr`.

use super::{Outcome, Result, TaskInput, write_rgbaz, write_z};
use crate::exr_io::Window;
use crate::facade::capture::{self, Rig};

pub(super) fn run(t: &TaskInput) -> Result<Outcome> {
    let p = t.params.capture_tile()?;
    let res = p.capture.resolution;
    let set = t.scene(crate::plan::InputRole::Set)?;
    // One build for the tiles of this capture (`GeometryMemo`).
    let capture = format!("{:?}", p.capture);
    let geometry = t.shared_geometry(crate::plan::InputRole::Set, &capture)?;
    let mut rig = Rig::with_geometry(&set, p.capture, geometry)?;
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
        rays: stats.total_rays() + tile.corners.len() as u64 * capture::RAYS_PER_CORNER,
        memory_bytes: stats.bvh_memory_bytes + stats.texture_memory_bytes,
        pool_cpu_seconds: stats.cpu_seconds,
        log: format!("{stats}"),
        render_cost: None,
    })
}
