//! Per-shot metrics: the error a Facade costs against the full set, and what each costs.
//! Pure arithmetic over pixels and figures; the shot_metrics task reads the renders and
//! writes what this computes.

use crate::plan::MetricsParams;
use crate::scene::FacadeMode;
use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, Serialize, Deserialize)]
pub(crate) struct FrameMetrics {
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

impl FrameMetrics {
    /// A frame rendered with the full set only (a shot without a Facade).
    pub(crate) fn unpaired(frame: i64, cpu_full_s: f64) -> FrameMetrics {
        FrameMetrics {
            frame,
            relmse: 0.0,
            noise_relmse: 0.0,
            bias_relmse: 0.0,
            psnr_db: None,
            smape: 0.0,
            max_abs_error: 0.0,
            pixels_compared: 0,
            cpu_full_s,
            cpu_facade_s: 0.0,
        }
    }

    /// A frame's Facade render compared with its full-set render, and the noise of both.
    pub(crate) fn compared(
        frame: i64,
        c: &Compared,
        noise_relmse: f64,
        cpu_full_s: f64,
        cpu_facade_s: f64,
    ) -> FrameMetrics {
        FrameMetrics {
            frame,
            relmse: c.relmse,
            noise_relmse,
            bias_relmse: (c.relmse - noise_relmse).max(0.0),
            psnr_db: c.psnr_db.is_finite().then_some(c.psnr_db),
            smape: c.smape,
            max_abs_error: c.max_abs_error,
            pixels_compared: c.pixels,
            cpu_full_s,
            cpu_facade_s,
        }
    }
}

#[derive(Debug, Clone, Serialize, Deserialize)]
pub(crate) struct ShotMetrics {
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

pub(crate) struct Compared {
    pub relmse: f64,
    pub psnr_db: f64,
    pub smape: f64,
    pub max_abs_error: f64,
    pub pixels: usize,
}

/// Errors of `x` against `y` (RGB), over the pixels `mask` selects.
pub(crate) fn compare(x: &[[f32; 4]], y: &[[f32; 4]], mask: impl Fn(usize) -> bool) -> Compared {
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

/// The heatmaps' scale: log10 of the per-pixel relative squared error.
pub(crate) const HEAT_LO: f32 = -4.0;
pub(crate) const HEAT_HI: f32 = 0.0;

/// A render's two independent half-sample images, when it has them.
pub(crate) type Halves<'a> = Option<(&'a [[f32; 4]], &'a [[f32; 4]])>;

/// Noise of the difference of two renders, each the mean of two independent halves a, b:
/// Var(mean) ~ (a - b)^2 / 4 per render, relative to the reference as relMSE is.
pub(crate) fn noise_relmse(
    facade: Halves,
    full: Halves,
    reference: &[[f32; 4]],
    mask: impl Fn(usize) -> bool,
) -> f64 {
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
            s += (var(&facade, i, c) + var(&full, i, c)) / (y * y + 0.01);
        }
    }
    s / (3 * n.max(1)) as f64
}

/// What a shot's metrics are made of besides its frames.
pub(crate) struct ShotCosts {
    /// Whether the shot has Facade renders.
    pub has_facade: bool,
    /// CPU seconds of every task that built its Facade, if it has one.
    pub facade_build_core_s: Option<f64>,
    pub memory_full_bytes: u64,
    pub memory_facade_bytes: Option<u64>,
}

/// A shot's metrics from its validated frames: measured per-frame costs, projected shot
/// costs (with its share of the Facade build), the mean error and the budget's verdict.
pub(crate) fn shot_metrics(
    p: &MetricsParams,
    validated: Vec<FrameMetrics>,
    costs: ShotCosts,
) -> ShotMetrics {
    let n = validated.len().max(1) as f64;
    let per_full = validated.iter().map(|f| f.cpu_full_s).sum::<f64>() / n;
    let has_facade = costs.has_facade;
    let per_facade = has_facade.then(|| validated.iter().map(|f| f.cpu_facade_s).sum::<f64>() / n);
    let build = costs.facade_build_core_s;
    let share = build.map(|b| b / p.facade_shared_by.max(1) as f64);
    let projected_full = per_full * p.frames as f64;
    let projected_facade = per_facade.map(|c| c * p.frames as f64 + share.unwrap_or(0.0));
    let error = has_facade.then(|| validated.iter().map(|f| f.relmse).sum::<f64>() / n);
    let bias = has_facade.then(|| validated.iter().map(|f| f.bias_relmse).sum::<f64>() / n);
    let noise = has_facade.then(|| validated.iter().map(|f| f.noise_relmse).sum::<f64>() / n);
    ShotMetrics {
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
        memory_full_bytes: costs.memory_full_bytes,
        memory_facade_bytes: costs.memory_facade_bytes,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn noise_is_the_variance_of_the_halves_relative_to_the_reference() {
        let reference = [[1.0f32, 1.0, 1.0, 1.0], [0.0, 0.0, 0.0, 0.0]];
        let a = [[1.2f32, 1.2, 1.2, 1.0], [0.0, 0.0, 0.0, 0.0]];
        let b = [[0.8f32, 0.8, 0.8, 1.0], [0.0, 0.0, 0.0, 0.0]];
        let one = noise_relmse(Some((&a, &b)), None, &reference, |i| i == 0);
        let expected = (0.4f32 as f64).powi(2) / 4.0 / 1.01;
        assert!((one - expected).abs() < 1e-6, "{one} vs {expected}");
        let both = noise_relmse(Some((&a, &b)), Some((&a, &b)), &reference, |i| i == 0);
        assert!((both - 2.0 * one).abs() < 1e-12);
        assert_eq!(noise_relmse(None, None, &reference, |_| true), 0.0);
    }

    #[test]
    fn bias_is_error_minus_noise_and_never_negative() {
        let c = compare(&[[1.1, 1.0, 1.0, 1.0]], &[[1.0, 1.0, 1.0, 1.0]], |_| true);
        let f = FrameMetrics::compared(1, &c, 0.5, 2.0, 1.0);
        assert_eq!(f.bias_relmse, 0.0);
        let f = FrameMetrics::compared(1, &c, 0.0, 2.0, 1.0);
        assert_eq!(f.bias_relmse, f.relmse);
        assert!(f.psnr_db.is_some());
    }
}
