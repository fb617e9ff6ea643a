//! `facade render`: one camera of a scene to an OpenEXR file and its statistics beside it.

use crate::error::{IoContext, IoOp};
use crate::render::{self, Prepared, RenderError, RenderSettings, RenderStats};
use crate::scene::Scene;
use std::path::{Path, PathBuf};

/// What a render wrote, and what a person should hear about it.
pub(crate) struct Rendered {
    pub stats: RenderStats,
    pub stats_path: PathBuf,
    pub width: u32,
    pub height: u32,
    /// Values beyond the half-float range, stored as infinity (`half` only).
    pub half_overflow: u64,
    /// Triangles skipped because they are degenerate in f32 relative to the camera.
    pub degenerate_triangles: usize,
    pub duplicate_triangles: usize,
    pub camera: String,
}

/// `OUT.stats.json` beside `OUT.exr`.
pub(crate) fn stats_path(out: &Path) -> PathBuf {
    out.with_extension("stats.json")
}

/// Renders `settings.camera` of `scene` into `out` (and `OUT.stats.json`). `on_start` hears
/// the camera's name and the rows to render, `on_rows` each finished batch of rows.
pub(crate) fn render_to_file(
    scene: &Scene,
    settings: &RenderSettings,
    out: &Path,
    half: bool,
    on_start: &dyn Fn(&str, u64),
    on_rows: &(dyn Fn(u64) + Sync),
) -> Result<Rendered, RenderError> {
    let prepared = Prepared::new(scene, settings.camera.as_deref())?;
    if let Some(t) = settings.tile {
        render::check_tile(t, prepared.camera.width, prepared.camera.height)?;
    }
    let rows = settings.tile.map_or(prepared.camera.height, |t| t.height) as u64;
    on_start(&prepared.camera.name, rows);
    let (image, stats) = render::render_with_progress(&prepared, settings, on_rows)?;
    let half_overflow = render::write_exr(&image, out, half)?;
    let json = serde_json::to_string_pretty(&stats).expect("render statistics serialise");
    let sp = stats_path(out);
    crate::atomic::write_bytes_atomically(&sp, json.as_bytes()).io(IoOp::Write, &sp)?;
    Ok(Rendered {
        stats,
        stats_path: sp,
        width: image.window.width,
        height: image.window.height,
        half_overflow,
        degenerate_triangles: prepared.geometry.degenerate_in_f32,
        duplicate_triangles: prepared.geometry.duplicates,
        camera: prepared.camera.name.clone(),
    })
}
