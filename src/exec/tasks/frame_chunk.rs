//! frame_chunk: some of a shot's production frames, at its production resolution and
//! spp, with its Facade (or the full set, for a shot without one). Writes
//! `<shot>.####.exr` per frame; the run copies them to `OUTPUT/shots/<shot>/`. Its CPU
//! time (in the manifest) is what the report sets beside the projected frame cost.

use super::validation_render::{camera_of, foreground_of, render_scene};
use super::{Outcome, Result, TaskInput};
use crate::render::{self, Prepared, RenderCost, RenderSettings};

/// The file a production frame is written to (inside the chunk's entry, and under
/// `OUTPUT/shots/<slug>/`).
pub(crate) fn frame_file(slug: &str, frame: i64) -> String {
    format!("{slug}.{frame:04}.exr")
}

pub(super) fn run(t: &TaskInput) -> Result<Outcome> {
    let p = t.params.frame_chunk()?;
    let foreground = foreground_of(t)?;
    let scene = render_scene(t, p.variant, p.mode, &foreground)?;
    let (mut rays, mut memory_bytes, mut cost) = (0, 0, RenderCost::default());
    for (frame, camera) in &p.frames {
        let cpu = crate::cpu_time::thread_cpu_seconds();
        // A production renderer prepares each frame anew: so does this, and its cost is
        // in the figure the projection is compared with.
        let prepared = Prepared::at(&scene, camera_of(camera));
        cost.prepare_cpu_s += crate::cpu_time::thread_cpu_seconds() - cpu;
        let (image, stats) = render::render(
            &prepared,
            &RenderSettings {
                spp: p.spp,
                seed: p.seed ^ *frame as u64,
                threads: t.threads,
                ..Default::default()
            },
        )?;
        render::write_exr(&image, &t.out.join(frame_file(&p.slug, *frame)), false)?;
        cost.render_cpu_s += stats.cpu_seconds;
        cost.samples += stats.samples;
        cost.pixels += image.rgba.len() as u64;
        rays += stats.total_rays();
        memory_bytes = stats.bvh_memory_bytes + stats.texture_memory_bytes;
    }
    Ok(Outcome {
        rays,
        memory_bytes,
        pool_cpu_seconds: cost.render_cpu_s,
        log: format!("{} frames at {} spp", p.frames.len(), p.spp),
        render_cost: Some(cost),
    })
}
