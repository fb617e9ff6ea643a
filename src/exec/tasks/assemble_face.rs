//! assemble_face: a face's tiles put together (bit-exactly what capturing the face whole
//! gives). Writes `face.exr` and `corners.exr`.

use super::{Outcome, Result, TaskInput, read_corners, read_rgbaz, write_rgbaz, write_z};
use crate::exr_io::Window;
use crate::facade::capture::{self, FaceTile};
use crate::render::Rect;

pub(super) fn run(t: &TaskInput) -> Result<Outcome> {
    let p = t.params.face()?;
    let face = p.face;
    let mut tiles = Vec::new();
    for u in &t.upstream {
        let (img, rgba, z) = read_rgbaz(&t.cache.output(&u.manifest.key, "tile.exr"))?;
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
            corners: read_corners(&t.cache.output(&u.manifest.key, "corners.exr"))?,
        });
    }
    let f = capture::assemble(face, p.resolution, &tiles)?;
    let full = Window::square;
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
