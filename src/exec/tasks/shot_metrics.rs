//! The shot_metrics task: each validated frame's Facade render against its converged
//! full-set reference (the arithmetic is `report::metrics`, the statistics `estimate`),
//! the frame's pictures (`report::images`), and the shot's costs; writes `metrics.json`
//! and the PNGs.

use super::validation_render::ConvergenceRecord;
use super::{
    Outcome, Result, TaskError, TaskInput, Upstream, read_json, read_mask, read_rgba, write_file,
    write_json,
};
use crate::estimate::Halves;
use crate::plan::{RenderParams, TaskKind, Variant};
use crate::report::flip;
use crate::report::images::{self, PICTURES};
use crate::report::metrics::{self, HEAT_HI, HEAT_LO, RenderInput, ShotCosts};
use crate::scene::FacadeMode;

/// The kinds of task whose CPU time is a Facade's build cost.
/// A selected Facade's build counts every candidate's: what the selection cost.
const FACADE_BUILD: [TaskKind; 5] = [
    TaskKind::CaptureTile,
    TaskKind::AssembleFace,
    TaskKind::MeshFace,
    TaskKind::FacadeAsset,
    TaskKind::FacadeSelect,
];

/// A validation render's outputs, read back.
struct Render {
    a: Vec<[f32; 4]>,
    b: Vec<[f32; 4]>,
    /// A reference's third stream.
    c: Option<Vec<[f32; 4]>>,
    record: ConvergenceRecord,
    cost: crate::render::RenderCost,
}

impl Render {
    fn read(t: &TaskInput, u: &Upstream) -> Result<Render> {
        let k = &u.manifest.key;
        let cost = u
            .manifest
            .render_cost
            .ok_or_else(|| TaskError::UpstreamOutput {
                path: t.cache.output(k, ""),
                what: "the render's manifest has no render_cost".into(),
            })?;
        let c = t.cache.output(k, "denominator.exr");
        Ok(Render {
            a: read_rgba(&t.cache.output(k, "half_a.exr"))?,
            b: read_rgba(&t.cache.output(k, "half_b.exr"))?,
            c: if c.exists() {
                Some(read_rgba(&c)?)
            } else {
                None
            },
            record: read_json(&t.cache.output(k, "convergence.json"))?,
            cost,
        })
    }

    fn input(&self) -> RenderInput<'_> {
        RenderInput {
            halves: Halves {
                a: &self.a,
                b: &self.b,
            },
            denominator: self.c.as_deref(),
            spp: self.record.spp,
            converged: self.record.converged,
            cost: self.cost,
        }
    }
}

pub(super) fn run(t: &TaskInput) -> Result<Outcome> {
    let p = t.params.metrics()?;
    let renders: Vec<(&Upstream, &RenderParams)> = t
        .upstream
        .iter()
        .filter(|u| u.kind == TaskKind::ValidationRender)
        .map(|u| Ok((u, u.params.render()?)))
        .collect::<Result<_>>()?;
    let fulls: Vec<_> = renders
        .iter()
        .filter(|(_, r)| r.variant == Variant::Full)
        .collect();
    let mut frames = Vec::new();
    let mut mem_full = 0;
    let mut mem_facade = None;
    let validation_core_s = renders.iter().map(|(u, _)| u.manifest.cpu_seconds).sum();
    for (k, (full, fp)) in fulls.iter().enumerate() {
        mem_full = mem_full.max(full.manifest.memory_bytes);
        let frame = p.validated.get(k).copied().unwrap_or(k as i64);
        let (w, h) = (fp.camera.width, fp.camera.height);
        let mask = read_mask(&t.cache.output(&full.manifest.key, "mask.exr"))?;
        let reference = Render::read(t, full)?;
        let facade = renders
            .iter()
            .find(|(_, r)| r.variant == Variant::Facade && r.camera == fp.camera);
        let Some((fu, _)) = facade else {
            frames.push(metrics::frame_metrics(
                frame,
                (w, h),
                &mask,
                &reference.input(),
                None,
                None,
            ));
            continue;
        };
        mem_facade = Some(mem_facade.unwrap_or(0).max(fu.manifest.memory_bytes));
        let test = Render::read(t, fu)?;
        // Pictures: both renders at one exposure, and where they differ.
        let (a, b) = (
            test.input().halves.image(),
            reference.input().halves.image(),
        );
        let exp = images::exposure(&b);
        let pictures = [
            images::tonemap(&b, exp, true),
            images::tonemap(&a, exp, p.mode == FacadeMode::Visible),
            images::heatmap(&a, &b, |i| mask[i], HEAT_LO, HEAT_HI),
        ];
        // FLIP over the measured pixels of what a reviewer sees: in lighting mode the
        // Facade's foreground over the reference's background, so the set behind the
        // foreground (which the Facade render does not draw) is not counted as error.
        let composite: Vec<[f32; 4]> = (0..a.len())
            .map(|i| if mask[i] { a[i] } else { b[i] })
            .collect();
        let flip_map = flip::flip_map(&pictures[0], &images::tonemap(&composite, exp, true), w, h);
        let flip = flip::mean_flip(&flip_map, |i| mask[i]);
        for (what, rgb) in PICTURES.iter().zip(&pictures) {
            write_file(
                &t.out.join(images::frame_picture(frame, what)),
                &images::encode_png(w, h, rgb)?,
            )?;
        }
        frames.push(metrics::frame_metrics(
            frame,
            (w, h),
            &mask,
            &reference.input(),
            Some(&test.input()),
            flip,
        ));
    }
    // The Facade's build: every task upstream that captured, assembled, meshed or
    // packaged it, by their own CPU clocks.
    let has_asset = t.upstream.iter().any(|u| u.kind.outputs_asset());
    let build = has_asset.then(|| {
        t.transitive
            .iter()
            .filter(|m| FACADE_BUILD.contains(&m.kind))
            .map(|m| m.cpu_seconds)
            .sum::<f64>()
    });
    let m = metrics::shot_metrics(
        p,
        frames,
        ShotCosts {
            facade_build_core_s: build,
            validation_core_s,
            memory_full_bytes: mem_full,
            memory_facade_bytes: mem_facade,
            rendered_frames: {
                let chunks: Vec<_> = t
                    .upstream
                    .iter()
                    .filter(|u| u.kind == TaskKind::FrameChunk)
                    .map(|u| {
                        Ok((
                            u.params.frame_chunk()?.frames.len() as u64,
                            u.manifest.cpu_seconds,
                        ))
                    })
                    .collect::<Result<_>>()?;
                (!chunks.is_empty()).then(|| {
                    chunks
                        .iter()
                        .fold((0, 0.0), |(n, s), (k, c)| (n + k, s + c))
                })
            },
        },
    );
    write_json(&t.out.join("metrics.json"), &m)?;
    Ok(Outcome {
        log: format!(
            "bias {:?} (95% {:?}), verdict {:?}, equal-error speedup {:?}",
            m.bias_relmse, m.bias_relmse_ci95, m.verdict, m.equal_error_speedup
        ),
        ..Default::default()
    })
}
