//! Per-shot metrics: the error a Facade costs against the full set, and what each costs.

use crate::error::{Error, Result};
use crate::exec::tasks::{Outcome, TaskInput};
use crate::plan::{MetricsParams, RenderParams, TaskKind, Variant};
use crate::scene::FacadeMode;
use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct FrameMetrics {
    pub frame: i64,
    /// relMSE of the Facade render against the full-set render: bias and noise together.
    pub relmse: f64,
    /// Monte Carlo noise of both renders, from their half-sample buffers.
    pub noise_relmse: f64,
    /// What the Facade itself costs: relmse - noise_relmse (at least 0).
    pub bias_relmse: f64,
    /// None where the images are identical (infinite PSNR).
    pub psnr_db: Option<f64>,
    pub smape: f64,
    pub max_abs_error: f64,
    pub pixels_compared: usize,
    pub cpu_full_s: f64,
    pub cpu_facade_s: f64,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct ShotMetrics {
    pub mode: FacadeMode,
    pub frames: u64,
    pub validated: Vec<FrameMetrics>,
    /// Measured: mean CPU seconds of one validation frame (at validation settings).
    pub cost_per_frame_full_core_s: f64,
    pub cost_per_frame_facade_core_s: Option<f64>,
    /// Projected: per-frame cost x frames (+ the shot's share of the Facade build).
    pub projected_cost_full_core_s: f64,
    pub projected_cost_facade_core_s: Option<f64>,
    /// Measured: CPU seconds of every task that built the Facade, and this shot's share.
    pub facade_build_core_s: Option<f64>,
    pub facade_share_core_s: Option<f64>,
    pub savings_percent: Option<f64>,
    /// Mean relMSE of the Facade render against the full-set render (bias + noise).
    pub error_relmse: Option<f64>,
    /// Its two parts: what the Facade costs, and the Monte Carlo noise of the renders.
    pub bias_relmse: Option<f64>,
    pub noise_relmse: Option<f64>,
    pub error_budget: f64,
    pub within_budget: Option<bool>,
    pub memory_full_bytes: u64,
    pub memory_facade_bytes: Option<u64>,
}

pub struct Compared {
    pub relmse: f64,
    pub psnr_db: f64,
    pub smape: f64,
    pub max_abs_error: f64,
    pub pixels: usize,
}

/// Errors of `x` against `y` (RGB), over the pixels `mask` selects.
pub fn compare(x: &[[f32; 4]], y: &[[f32; 4]], mask: impl Fn(usize) -> bool) -> Compared {
    let (mut rel, mut se, mut smape, mut max, mut n, mut peak) =
        (0.0, 0.0, 0.0, 0f64, 0usize, 0f64);
    for i in 0..x.len().min(y.len()) {
        if !mask(i) {
            continue;
        }
        n += 1;
        for c in 0..3 {
            let (a, b) = (x[i][c] as f64, y[i][c] as f64);
            let d = a - b;
            rel += d * d / (b * b + 0.01);
            se += d * d;
            smape += if a.abs() + b.abs() > 0.0 {
                2.0 * d.abs() / (a.abs() + b.abs())
            } else {
                0.0
            };
            max = max.max(d.abs());
            peak = peak.max(b.abs());
        }
    }
    let m = (3 * n.max(1)) as f64;
    let mse = se / m;
    Compared {
        relmse: rel / m,
        psnr_db: if mse > 0.0 {
            10.0 * (peak.max(1.0).powi(2) / mse).log10()
        } else {
            f64::INFINITY
        },
        smape: smape / m,
        max_abs_error: max,
        pixels: n,
    }
}

fn read_rgba(path: &std::path::Path) -> Result<Vec<[f32; 4]>> {
    let img = crate::exr_io::read(path)
        .map_err(|m| Error::Internal(format!("{}: {m}", path.display())))?;
    let get = |n: &str| {
        img.channel(n)
            .ok_or_else(|| Error::Internal(format!("{}: no channel {n}", path.display())))
    };
    let (r, g, b, a) = (get("R")?, get("G")?, get("B")?, get("A")?);
    Ok((0..r.len()).map(|i| [r[i], g[i], b[i], a[i]]).collect())
}

/// The heatmaps' scale: log10 of the per-pixel relative squared error.
pub const HEAT_LO: f32 = -4.0;
pub const HEAT_HI: f32 = 0.0;

type Halves = Option<(Vec<[f32; 4]>, Vec<[f32; 4]>)>;

/// Noise of the difference of two renders, each the mean of two independent halves a, b:
/// Var(mean) ~ (a - b)^2 / 4 per render, relative to the reference as relMSE is.
fn noise_relmse(
    t: &TaskInput,
    facade: &crate::hash::TaskKey,
    full: &crate::hash::TaskKey,
    reference: &[[f32; 4]],
    mask: impl Fn(usize) -> bool,
) -> Result<f64> {
    let halves = |k: &crate::hash::TaskKey| -> Result<Halves> {
        let b = t.cache.output(k, "half_b.exr");
        if !b.exists() {
            return Ok(None);
        }
        Ok(Some((
            read_rgba(&t.cache.output(k, "half_a.exr"))?,
            read_rgba(&b)?,
        )))
    };
    let (hf, hr) = (halves(facade)?, halves(full)?);
    let var = |h: &Halves, i: usize, c: usize| {
        h.as_ref()
            .map_or(0.0, |(a, b)| ((a[i][c] - b[i][c]) as f64).powi(2) / 4.0)
    };
    let mut s = 0.0;
    let mut n = 0usize;
    for (i, px) in reference.iter().enumerate() {
        if !mask(i) {
            continue;
        }
        n += 1;
        for (c, y) in px[..3].iter().enumerate() {
            let y = *y as f64;
            s += (var(&hf, i, c) + var(&hr, i, c)) / (y * y + 0.01);
        }
    }
    Ok(s / (3 * n.max(1)) as f64)
}

pub fn shot_metrics(t: &TaskInput) -> Result<Outcome> {
    let p: MetricsParams =
        serde_json::from_value(t.params.clone()).map_err(|e| Error::Internal(e.to_string()))?;
    let renders: Vec<(&crate::exec::tasks::Upstream, RenderParams)> = t
        .upstream
        .iter()
        .filter(|u| u.kind == TaskKind::ValidationRender)
        .map(|u| {
            Ok((
                u,
                serde_json::from_value::<RenderParams>(u.params.clone())
                    .map_err(|e| Error::Internal(e.to_string()))?,
            ))
        })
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
            validated.push(FrameMetrics {
                frame,
                relmse: 0.0,
                noise_relmse: 0.0,
                bias_relmse: 0.0,
                psnr_db: None,
                smape: 0.0,
                max_abs_error: 0.0,
                pixels_compared: 0,
                cpu_full_s: full.manifest.cpu_seconds,
                cpu_facade_s: 0.0,
            });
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
        let c = compare(&a, &b, in_mask);
        let noise = noise_relmse(t, &fu.manifest.key, &full.manifest.key, &b, in_mask)?;
        // Pictures: both renders at one exposure, and where they differ.
        let (w, h) = (fp.camera.width, fp.camera.height);
        let exp = super::images::exposure(&b);
        super::images::write_png(
            &t.out.join(format!("frame_{frame}_reference.png")),
            w,
            h,
            &super::images::tonemap(&b, exp, true),
        )?;
        super::images::write_png(
            &t.out.join(format!("frame_{frame}_facade.png")),
            w,
            h,
            &super::images::tonemap(&a, exp, p.mode == FacadeMode::Visible),
        )?;
        super::images::write_png(
            &t.out.join(format!("frame_{frame}_heatmap.png")),
            w,
            h,
            &super::images::heatmap(&a, &b, in_mask, HEAT_LO, HEAT_HI),
        )?;
        validated.push(FrameMetrics {
            frame,
            relmse: c.relmse,
            noise_relmse: noise,
            bias_relmse: (c.relmse - noise).max(0.0),
            psnr_db: c.psnr_db.is_finite().then_some(c.psnr_db),
            smape: c.smape,
            max_abs_error: c.max_abs_error,
            pixels_compared: c.pixels,
            cpu_full_s: full.manifest.cpu_seconds,
            cpu_facade_s: fu.manifest.cpu_seconds,
        });
    }
    let n = validated.len().max(1) as f64;
    let per_full = validated.iter().map(|f| f.cpu_full_s).sum::<f64>() / n;
    let has_facade = renders.iter().any(|(_, r)| r.variant == Variant::Facade);
    let per_facade = has_facade.then(|| validated.iter().map(|f| f.cpu_facade_s).sum::<f64>() / n);
    // The Facade's build cost: the CPU time of every task that made it (its tiles, faces,
    // meshes and the asset), from their cache entries.
    let builds_facade = |k: TaskKind| {
        matches!(
            k,
            TaskKind::CaptureTile
                | TaskKind::AssembleFace
                | TaskKind::MeshFace
                | TaskKind::FacadeAsset
        )
    };
    let build = t
        .upstream
        .iter()
        .any(|u| u.kind == TaskKind::FacadeAsset)
        .then(|| {
            t.transitive
                .iter()
                .filter(|m| builds_facade(m.kind))
                .map(|m| m.cpu_seconds)
                .sum::<f64>()
        });
    let share = build.map(|b| b / p.facade_shared_by.max(1) as f64);
    let projected_full = per_full * p.frames as f64;
    let projected_facade = per_facade.map(|c| c * p.frames as f64 + share.unwrap_or(0.0));
    let error = has_facade.then(|| validated.iter().map(|f| f.relmse).sum::<f64>() / n);
    let bias = has_facade.then(|| validated.iter().map(|f| f.bias_relmse).sum::<f64>() / n);
    let noise = has_facade.then(|| validated.iter().map(|f| f.noise_relmse).sum::<f64>() / n);
    let m = ShotMetrics {
        mode: p.mode,
        frames: p.frames,
        validated,
        cost_per_frame_full_core_s: per_full,
        cost_per_frame_facade_core_s: per_facade,
        projected_cost_full_core_s: projected_full,
        projected_cost_facade_core_s: projected_facade,
        facade_build_core_s: build,
        facade_share_core_s: share,
        savings_percent: projected_facade.map(|f| 100.0 * (1.0 - f / projected_full.max(1e-12))),
        error_relmse: error,
        bias_relmse: bias,
        noise_relmse: noise,
        error_budget: p.error_budget,
        // The budget is for what the Facade costs, not for the validation's own noise.
        within_budget: bias.map(|e| e <= p.error_budget),
        memory_full_bytes: mem_full,
        memory_facade_bytes: mem_facade,
    };
    std::fs::write(
        t.out.join("metrics.json"),
        serde_json::to_vec_pretty(&m).unwrap(),
    )
    .map_err(|e| Error::output(t.out, e))?;
    Ok(Outcome {
        log: format!(
            "error {:?}, savings {:?}%",
            m.error_relmse, m.savings_percent
        ),
        ..Default::default()
    })
}
