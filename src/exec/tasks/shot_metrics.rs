//! The shot_metrics task: each validated frame's Facade render against its full-set
//! render (the arithmetic is `report::metrics`), the frame's pictures (`report::images`),
//! and the shot's costs; writes `metrics.json` and the PNGs.

use super::{Outcome, Result, TaskInput, Upstream, params, read_rgba, write_file, write_json};
use crate::hash::TaskKey;
use crate::plan::{MetricsParams, RenderParams, TaskKind, Variant};
use crate::report::images::{self, PICTURES};
use crate::report::metrics::{self, FrameMetrics, HEAT_HI, HEAT_LO, ShotCosts};
use crate::scene::FacadeMode;

/// The kinds of task whose CPU time is a Facade's build cost.
const FACADE_BUILD: [TaskKind; 4] = [
    TaskKind::CaptureTile,
    TaskKind::AssembleFace,
    TaskKind::MeshFace,
    TaskKind::FacadeAsset,
];

type HalfImages = Option<(Vec<[f32; 4]>, Vec<[f32; 4]>)>;

/// A render's half-sample images, if it was split in two (spp of at least 2).
fn halves(t: &TaskInput, k: &TaskKey) -> Result<HalfImages> {
    let b = t.cache.output(k, "half_b.exr");
    if !b.exists() {
        return Ok(None);
    }
    Ok(Some((
        read_rgba(&t.cache.output(k, "half_a.exr"))?,
        read_rgba(&b)?,
    )))
}

fn as_slices(h: &HalfImages) -> metrics::Halves<'_> {
    h.as_ref().map(|(a, b)| (a.as_slice(), b.as_slice()))
}

pub(super) fn run(t: &TaskInput) -> Result<Outcome> {
    let p: MetricsParams = params(t, t.params)?;
    let renders: Vec<(&Upstream, RenderParams)> = t
        .upstream
        .iter()
        .filter(|u| u.kind == TaskKind::ValidationRender)
        .map(|u| Ok((u, params::<RenderParams>(t, &u.params)?)))
        .collect::<Result<_>>()?;
    let fulls: Vec<_> = renders
        .iter()
        .filter(|(_, r)| r.variant == Variant::Full)
        .collect();
    let mut validated = Vec::new();
    let mut mem_full = 0;
    let mut mem_facade = None;
    for (k, (full, fp)) in fulls.iter().enumerate() {
        mem_full = mem_full.max(full.manifest.memory_bytes);
        let facade = renders
            .iter()
            .find(|(_, r)| r.variant == Variant::Facade && r.camera == fp.camera);
        let frame = p.validated.get(k).copied().unwrap_or(k as i64);
        let Some((fu, _)) = facade else {
            validated.push(FrameMetrics::unpaired(frame, full.manifest.cpu_seconds));
            continue;
        };
        mem_facade = Some(mem_facade.unwrap_or(0).max(fu.manifest.memory_bytes));
        let a = read_rgba(&t.cache.output(&fu.manifest.key, "image.exr"))?;
        let b = read_rgba(&t.cache.output(&full.manifest.key, "image.exr"))?;
        // Lighting mode: only the foreground counts (the Facade render is empty behind it).
        let in_mask = |i: usize| match p.mode {
            FacadeMode::Lighting => a[i][3] >= 0.999,
            FacadeMode::Visible => true,
        };
        let c = metrics::compare(&a, &b, in_mask);
        let (hf, hr) = (halves(t, &fu.manifest.key)?, halves(t, &full.manifest.key)?);
        let noise = metrics::noise_relmse(as_slices(&hf), as_slices(&hr), &b, in_mask);
        // Pictures: both renders at one exposure, and where they differ.
        let (w, h) = (fp.camera.width, fp.camera.height);
        let exp = images::exposure(&b);
        let pictures = [
            images::tonemap(&b, exp, true),
            images::tonemap(&a, exp, p.mode == FacadeMode::Visible),
            images::heatmap(&a, &b, in_mask, HEAT_LO, HEAT_HI),
        ];
        for (what, rgb) in PICTURES.iter().zip(&pictures) {
            write_file(
                &t.out.join(images::frame_picture(frame, what)),
                &images::encode_png(w, h, rgb)?,
            )?;
        }
        validated.push(FrameMetrics::compared(
            frame,
            &c,
            noise,
            full.manifest.cpu_seconds,
            fu.manifest.cpu_seconds,
        ));
    }
    // The Facade's build: every task upstream that captured, assembled, meshed or
    // packaged it, by their own CPU clocks.
    let has_asset = t.upstream.iter().any(|u| u.kind == TaskKind::FacadeAsset);
    let build = has_asset.then(|| {
        t.transitive
            .iter()
            .filter(|m| FACADE_BUILD.contains(&m.kind))
            .map(|m| m.cpu_seconds)
            .sum::<f64>()
    });
    let m = metrics::shot_metrics(
        &p,
        validated,
        ShotCosts {
            has_facade: renders.iter().any(|(_, r)| r.variant == Variant::Facade),
            facade_build_core_s: build,
            memory_full_bytes: mem_full,
            memory_facade_bytes: mem_facade,
        },
    );
    write_json(&t.out.join("metrics.json"), &m)?;
    Ok(Outcome {
        log: format!(
            "error {:?}, savings {:?}%",
            m.error_relmse, m.savings_percent
        ),
        ..Default::default()
    })
}
