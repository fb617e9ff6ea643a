//! Per-shot metrics: the error a Facade costs against the converged full-set reference,
//! with a 95% interval and a verdict, and what each costs at the shot's production
//! settings. Pure arithmetic over pixels and figures; the shot_metrics task reads the
//! renders and writes what this computes. The statistics are `estimate`'s; the cost
//! model is documented in docs/measurement.md.

use crate::estimate::{self, Blocks, Halves, RELMSE_EPSILON};
use crate::plan::MetricsParams;
use crate::render::RenderCost;
use crate::scene::FacadeMode;
use crate::settings::Production;
use serde::{Deserialize, Serialize};

/// A shot's verdict against its error budget, from the bias's 95% interval.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub(crate) enum Verdict {
    /// The interval's upper end is within the budget.
    Within,
    /// The interval's lower end is over the budget.
    Over,
    /// Neither: the interval straddles the budget, or the renders stayed too noisy.
    Inconclusive,
}

impl Verdict {
    pub(crate) fn name(self) -> &'static str {
        match self {
            Verdict::Within => "within",
            Verdict::Over => "over",
            Verdict::Inconclusive => "inconclusive",
        }
    }
}

/// What one validation render measured of itself.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub(crate) struct RenderFigures {
    /// Samples per pixel it converged at (both halves).
    pub spp: u32,
    /// Its own noise (relMSE against its expectation, relative to the reference).
    pub noise_relmse: f64,
    /// Whether it reached its noise target before `max_spp`.
    pub converged: bool,
    /// noise x spp: the noise one sample per pixel gives; at n spp it is this / n.
    pub noise_relmse_per_spp: f64,
    /// Fixed CPU seconds per frame: scene assembly, BVH and light tables.
    pub prepare_core_s: f64,
    /// CPU seconds per camera sample.
    pub core_s_per_sample: f64,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
pub(crate) struct FrameMetrics {
    pub frame: i64,
    /// Pixels measured (the foreground's in `lighting` mode, all in `visible`).
    pub pixels_compared: usize,
    pub reference: RenderFigures,
    pub facade: Option<RenderFigures>,
    /// relMSE of the Facade render against the reference: bias and noise together.
    pub relmse: Option<f64>,
    /// The noise of both renders in that relMSE.
    pub noise_relmse: Option<f64>,
    /// The Facade's own error, noise removed: an unbiased estimate of the relMSE between
    /// the two renders' expectations (slightly negative when the bias is below what the
    /// noise resolves), and its 95% interval.
    pub bias_relmse: Option<f64>,
    pub bias_relmse_ci95: Option<[f64; 2]>,
    /// Mean FLIP (perceptual difference, 0 to 1) of the tone-mapped pictures.
    pub flip: Option<f64>,
    /// None where the images are identical (infinite PSNR).
    pub psnr_db: Option<f64>,
    pub max_abs_error: Option<f64>,
}

/// Per-frame cost at other settings: `fixed + pixels x spp x per_sample`.
#[derive(Debug, Clone, Copy, Serialize, Deserialize)]
pub(crate) struct FrameCostModel {
    pub fixed_core_s: f64,
    pub core_s_per_sample: f64,
}

impl FrameCostModel {
    fn of<'a>(renders: impl Iterator<Item = &'a RenderFigures>) -> Option<FrameCostModel> {
        let (mut fixed, mut per, mut n) = (0.0, 0.0, 0);
        for r in renders {
            fixed += r.prepare_core_s;
            per += r.core_s_per_sample;
            n += 1;
        }
        (n > 0).then(|| FrameCostModel {
            fixed_core_s: fixed / n as f64,
            core_s_per_sample: per / n as f64,
        })
    }

    pub(crate) fn frame_core_s(&self, pixels: u64, spp: f64) -> f64 {
        self.fixed_core_s + pixels as f64 * spp * self.core_s_per_sample
    }
}

/// The seed's "less noise for less render time": what a frame at production size costs
/// the full set and the Facade to reach the same foreground relMSE.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub(crate) struct EqualError {
    /// The relMSE compared at: what the full set reaches at the shot's production spp.
    pub target_relmse: f64,
    pub full_core_s: f64,
    pub facade_core_s: f64,
    /// Samples per pixel the Facade needs for it (its bias bound leaves the rest for noise).
    pub facade_spp: f64,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
pub(crate) struct ShotMetrics {
    pub mode: FacadeMode,
    pub frames: u64,
    pub production: Production,
    pub validated: Vec<FrameMetrics>,
    /// Measured cost model per frame, from the validation renders.
    pub cost_model_full: FrameCostModel,
    pub cost_model_facade: Option<FrameCostModel>,
    /// Projected: one frame at production settings.
    pub cost_per_frame_full_core_s: f64,
    pub cost_per_frame_facade_core_s: Option<f64>,
    /// Projected: per-frame cost x frames (+ the shot's share of the Facade build).
    pub projected_cost_full_core_s: f64,
    pub projected_cost_facade_core_s: Option<f64>,
    /// Measured: CPU seconds of every task that built the Facade, and this shot's share.
    pub facade_build_core_s: Option<f64>,
    pub facade_share_core_s: Option<f64>,
    pub savings_percent: Option<f64>,
    /// Measured: CPU seconds the validation renders took (what the measurement cost).
    pub validation_core_s: f64,
    /// Mean over validated frames: relMSE against the reference (bias + noise), its noise.
    pub error_relmse: Option<f64>,
    pub noise_relmse: Option<f64>,
    /// Mean over validated frames of the Facade's bias, with a 95% block-bootstrap interval.
    pub bias_relmse: Option<f64>,
    pub bias_relmse_ci95: Option<[f64; 2]>,
    pub flip: Option<f64>,
    pub error_budget: f64,
    pub verdict: Option<Verdict>,
    /// Why the verdict is what it is, in a sentence.
    pub verdict_reason: Option<String>,
    pub equal_error: Option<EqualError>,
    /// full_core_s / facade_core_s of [`EqualError`].
    pub equal_error_speedup: Option<f64>,
    /// Why there is no speedup figure, when there is none.
    pub equal_error_note: Option<String>,
    pub memory_full_bytes: u64,
    pub memory_facade_bytes: Option<u64>,
    /// Where the frames stage rendered the shot's frames: what they cost, against the
    /// projection.
    pub rendered_frames: Option<RenderedFrames>,
}

/// The frames stage's measured cost beside the projection for the same frames.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub(crate) struct RenderedFrames {
    pub frames: u64,
    /// Measured: CPU seconds per frame (whole frame_chunk tasks, per-thread clocks).
    pub core_s_per_frame: f64,
    /// The projection for those frames (with the Facade, or the full set without one).
    pub projected_core_s_per_frame: f64,
    /// (projected - measured) / measured, in percent.
    pub projection_error_percent: f64,
}

/// One render as the metrics read it.
pub(crate) struct RenderInput<'a> {
    pub halves: Halves<'a>,
    /// A reference's third stream, independent of its halves: the bias's relMSE
    /// denominator (`estimate` says why).
    pub denominator: Option<estimate::Pixels<'a>>,
    pub spp: u32,
    pub converged: bool,
    pub cost: RenderCost,
}

fn figures(r: &RenderInput, reference: Halves, mask: &[bool]) -> RenderFigures {
    let noise = estimate::noise_relmse(r.halves, reference, mask);
    RenderFigures {
        spp: r.spp,
        noise_relmse: noise,
        converged: r.converged,
        noise_relmse_per_spp: noise * r.spp as f64,
        prepare_core_s: r.cost.prepare_cpu_s,
        core_s_per_sample: r.cost.per_sample_s(),
    }
}

struct Compared {
    relmse: f64,
    psnr_db: f64,
    max_abs_error: f64,
}

/// Errors of `x` against `y` (RGB), over the pixels `mask` selects.
fn compare(x: &[[f32; 4]], y: &[[f32; 4]], mask: &[bool]) -> Compared {
    let (mut rel, mut se, mut max, mut n, mut peak) = (0.0, 0.0, 0f64, 0usize, 0f64);
    for i in (0..x.len().min(y.len())).filter(|&i| mask[i]) {
        n += 1;
        for c in 0..3 {
            let (a, b) = (x[i][c] as f64, y[i][c] as f64);
            let d = a - b;
            rel += d * d / (b * b + RELMSE_EPSILON);
            se += d * d;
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
        max_abs_error: max,
    }
}

/// The seed of every interval: fixed, so a report is the same on every run.
const BOOTSTRAP_SEED: u64 = 0xb007_57a9;

/// A validated frame: the reference's own figures and, with a Facade render, the error
/// against it. Also returns the per-block bias estimates the shot's interval resamples.
pub(crate) fn frame_metrics(
    frame: i64,
    (width, height): (u32, u32),
    mask: &[bool],
    reference: &RenderInput,
    facade: Option<&RenderInput>,
    flip: Option<f64>,
) -> (FrameMetrics, Option<Blocks>) {
    let pixels = mask.iter().filter(|m| **m).count();
    let ref_figures = figures(reference, reference.halves, mask);
    let Some(f) = facade else {
        let m = FrameMetrics {
            frame,
            pixels_compared: pixels,
            reference: ref_figures,
            facade: None,
            relmse: None,
            noise_relmse: None,
            bias_relmse: None,
            bias_relmse_ci95: None,
            flip: None,
            psnr_db: None,
            max_abs_error: None,
        };
        return (m, None);
    };
    let fac_figures = figures(f, reference.halves, mask);
    let reference_mean = reference.halves.image();
    let c = compare(&f.halves.image(), &reference_mean, mask);
    let denominator = reference.denominator.unwrap_or(&reference_mean);
    let blocks =
        estimate::bias_blocks(f.halves, reference.halves, denominator, width, height, mask);
    let bias = estimate::bootstrap_mean(std::slice::from_ref(&blocks), BOOTSTRAP_SEED);
    let m = FrameMetrics {
        frame,
        pixels_compared: pixels,
        noise_relmse: Some(ref_figures.noise_relmse + fac_figures.noise_relmse),
        reference: ref_figures,
        facade: Some(fac_figures),
        relmse: Some(c.relmse),
        bias_relmse: bias.map(|b| b.value),
        bias_relmse_ci95: bias.map(|b| [b.ci95.lo.max(0.0), b.ci95.hi.max(0.0)]),
        flip,
        psnr_db: c.psnr_db.is_finite().then_some(c.psnr_db),
        max_abs_error: Some(c.max_abs_error),
    };
    (m, Some(blocks))
}

/// What a shot's metrics are made of besides its frames.
pub(crate) struct ShotCosts {
    /// CPU seconds of every task that built its Facade, if it has one.
    pub facade_build_core_s: Option<f64>,
    /// CPU seconds of its validation renders.
    pub validation_core_s: f64,
    pub memory_full_bytes: u64,
    pub memory_facade_bytes: Option<u64>,
    /// Frames the frames stage rendered and their CPU seconds, if it ran.
    pub rendered_frames: Option<(u64, f64)>,
}

fn mean(v: impl Iterator<Item = f64>) -> Option<f64> {
    let (s, n) = v.fold((0.0, 0), |(s, n), x| (s + x, n + 1));
    (n > 0).then(|| s / n as f64)
}

/// The verdict and its reason, from the shot's interval and its frames' noise.
fn verdict(budget: f64, ci: Option<[f64; 2]>, frames: &[FrameMetrics]) -> (Verdict, String) {
    let Some([lo, hi]) = ci else {
        return (
            Verdict::Inconclusive,
            "no pixel was measured (is the foreground in view?)".into(),
        );
    };
    // Noise this large, left by a render the max_spp cap stopped, leaves the interval
    // too wide to trust beside the budget. (Renders that met their own noise target can
    // still add up to more against the reference when the Facade is much brighter: the
    // interval then speaks for itself.)
    let capped = |f: &FrameMetrics| {
        !f.reference.converged || f.facade.as_ref().is_some_and(|r| !r.converged)
    };
    if let Some(f) = frames
        .iter()
        .find(|f| capped(f) && f.noise_relmse.is_some_and(|n| n > budget / 4.0))
    {
        return (
            Verdict::Inconclusive,
            format!(
                "frame {}: the renders' noise {:.2e} is over a quarter of the budget {budget:.2e} at the max_spp cap (reference {} spp, Facade {} spp); raise validate.max_spp",
                f.frame,
                f.noise_relmse.unwrap_or(0.0),
                f.reference.spp,
                f.facade.as_ref().map_or(0, |r| r.spp)
            ),
        );
    }
    if hi <= budget {
        (
            Verdict::Within,
            format!("bias at most {hi:.2e} (95%), within the budget {budget:.2e}"),
        )
    } else if lo > budget {
        (
            Verdict::Over,
            format!("bias at least {lo:.2e} (95%), over the budget {budget:.2e}"),
        )
    } else {
        (
            Verdict::Inconclusive,
            format!(
                "the bias's interval [{lo:.2e}, {hi:.2e}] contains the budget {budget:.2e}; render more samples (validate.max_spp) or add frames"
            ),
        )
    }
}

/// Equal-error cost per frame at production size, from each render's measured noise per
/// spp and cost model; the Facade's bias bound `bias_hi` is an error no spp removes.
fn equal_error(
    frames: &[FrameMetrics],
    production: &Production,
    bias_hi: f64,
) -> Result<EqualError, String> {
    let pairs: Vec<(&RenderFigures, &RenderFigures)> = frames
        .iter()
        .filter_map(|f| Some((&f.reference, f.facade.as_ref()?)))
        .collect();
    if pairs.is_empty() {
        return Err("no Facade render to compare".into());
    }
    let n = pairs.len() as f64;
    let pixels = production.pixels();
    let spp = production.spp.get() as f64;
    let target = pairs
        .iter()
        .map(|(r, _)| r.noise_relmse_per_spp / spp)
        .sum::<f64>()
        / n;
    if target <= bias_hi {
        return Err(format!(
            "the Facade's bias (up to {bias_hi:.2e}) is above the noise the full set reaches at {spp} spp ({target:.2e}): no number of samples brings the Facade down to it"
        ));
    }
    let (mut full, mut facade, mut facade_spp) = (0.0, 0.0, 0.0);
    for (r, f) in &pairs {
        full += r.prepare_core_s + pixels as f64 * spp * r.core_s_per_sample;
        let s = (f.noise_relmse_per_spp / (target - bias_hi)).max(1.0);
        facade += f.prepare_core_s + pixels as f64 * s * f.core_s_per_sample;
        facade_spp += s;
    }
    Ok(EqualError {
        target_relmse: target,
        full_core_s: full / n,
        facade_core_s: facade / n,
        facade_spp: facade_spp / n,
    })
}

/// A shot's metrics from its validated frames: measured cost models projected to
/// production settings (with its share of the Facade build), the bias with its interval
/// over all frames, the verdict, and the equal-error speedup.
pub(crate) fn shot_metrics(
    p: &MetricsParams,
    frames: Vec<(FrameMetrics, Option<Blocks>)>,
    costs: ShotCosts,
) -> ShotMetrics {
    let blocks: Vec<Blocks> = frames.iter().filter_map(|(_, b)| b.clone()).collect();
    let validated: Vec<FrameMetrics> = frames.into_iter().map(|(f, _)| f).collect();
    let has_facade = validated.iter().any(|f| f.facade.is_some());
    let model_full =
        FrameCostModel::of(validated.iter().map(|f| &f.reference)).unwrap_or(FrameCostModel {
            fixed_core_s: 0.0,
            core_s_per_sample: 0.0,
        });
    let model_facade = FrameCostModel::of(validated.iter().filter_map(|f| f.facade.as_ref()));
    let (pixels, spp) = (p.production.pixels(), p.production.spp.get() as f64);
    let per_full = model_full.frame_core_s(pixels, spp);
    let per_facade = model_facade.map(|m| m.frame_core_s(pixels, spp));
    let build = costs.facade_build_core_s.filter(|_| has_facade);
    let share = build.map(|b| b / p.facade_shared_by.max(1) as f64);
    let projected_full = per_full * p.frames as f64;
    let projected_facade = per_facade.map(|c| c * p.frames as f64 + share.unwrap_or(0.0));
    let bias = has_facade
        .then(|| estimate::bootstrap_mean(&blocks, BOOTSTRAP_SEED))
        .flatten();
    let ci = bias.map(|b| [b.ci95.lo.max(0.0), b.ci95.hi.max(0.0)]);
    let (verdict, reason) = if has_facade {
        let (v, r) = verdict(p.error_budget, ci, &validated);
        (Some(v), Some(r))
    } else {
        (None, None)
    };
    let (eq, eq_note) = match (has_facade, ci) {
        (false, _) => (None, None),
        (true, None) => (None, Some("no pixel was measured".to_string())),
        (true, Some([_, hi])) => match equal_error(&validated, &p.production, hi) {
            Ok(e) => (Some(e), None),
            Err(note) => (None, Some(note)),
        },
    };
    ShotMetrics {
        mode: p.mode,
        frames: p.frames,
        production: p.production,
        cost_model_full: model_full,
        cost_model_facade: model_facade,
        cost_per_frame_full_core_s: per_full,
        cost_per_frame_facade_core_s: per_facade,
        projected_cost_full_core_s: projected_full,
        projected_cost_facade_core_s: projected_facade,
        facade_build_core_s: build,
        facade_share_core_s: share,
        savings_percent: projected_facade.map(|f| 100.0 * (1.0 - f / projected_full.max(1e-12))),
        validation_core_s: costs.validation_core_s,
        error_relmse: mean(validated.iter().filter_map(|f| f.relmse)),
        noise_relmse: mean(validated.iter().filter_map(|f| f.noise_relmse)),
        bias_relmse: bias.map(|b| b.value),
        bias_relmse_ci95: ci,
        flip: mean(validated.iter().filter_map(|f| f.flip)),
        error_budget: p.error_budget,
        verdict,
        verdict_reason: reason,
        equal_error_speedup: eq
            .as_ref()
            .map(|e| e.full_core_s / e.facade_core_s.max(1e-12)),
        equal_error: eq,
        equal_error_note: eq_note,
        memory_full_bytes: costs.memory_full_bytes,
        memory_facade_bytes: costs.memory_facade_bytes,
        rendered_frames: costs
            .rendered_frames
            .filter(|(n, _)| *n > 0)
            .map(|(n, core_s)| {
                let measured = core_s / n as f64;
                let projected = per_facade.unwrap_or(per_full);
                RenderedFrames {
                    frames: n,
                    core_s_per_frame: measured,
                    projected_core_s_per_frame: projected,
                    projection_error_percent: 100.0 * (projected - measured) / measured.max(1e-12),
                }
            }),
        validated,
    }
}

/// The heatmaps' scale: log10 of the per-pixel relative squared error.
pub(crate) const HEAT_LO: f32 = -4.0;
pub(crate) const HEAT_HI: f32 = 0.0;

#[cfg(test)]
mod tests {
    use super::*;

    fn figures(spp: u32, noise: f64, prepare: f64, per_sample: f64) -> RenderFigures {
        RenderFigures {
            spp,
            noise_relmse: noise,
            converged: true,
            noise_relmse_per_spp: noise * spp as f64,
            prepare_core_s: prepare,
            core_s_per_sample: per_sample,
        }
    }

    fn frame(noise: f64) -> FrameMetrics {
        FrameMetrics {
            frame: 1,
            pixels_compared: 100,
            reference: figures(512, 2.48 / 512.0, 1.2, 31.8e-3 / 14400.0),
            facade: Some(figures(128, 0.44 / 128.0, 0.05, 4.1e-3 / 14400.0)),
            relmse: Some(noise),
            noise_relmse: Some(noise),
            bias_relmse: Some(1e-3),
            bias_relmse_ci95: Some([5e-4, 2e-3]),
            flip: None,
            psnr_db: None,
            max_abs_error: None,
        }
    }

    #[test]
    fn verdicts_follow_the_interval_and_the_noise() {
        let f = [frame(0.005)];
        assert_eq!(verdict(0.05, Some([0.0, 0.01]), &f).0, Verdict::Within);
        assert_eq!(verdict(0.05, Some([0.06, 0.09]), &f).0, Verdict::Over);
        assert_eq!(
            verdict(0.05, Some([0.04, 0.06]), &f).0,
            Verdict::Inconclusive
        );
        // Noise over a quarter of the budget makes it inconclusive when the cap stopped
        // a render, not when both met their own targets (the interval then decides).
        let mut capped = frame(0.02);
        capped.reference.converged = false;
        let (v, why) = verdict(0.05, Some([0.0, 0.01]), &[capped]);
        assert_eq!(v, Verdict::Inconclusive);
        assert!(why.contains("noise"), "{why}");
        assert_eq!(
            verdict(0.05, Some([0.0, 0.01]), &[frame(0.02)]).0,
            Verdict::Within
        );
        assert_eq!(verdict(0.05, None, &f).0, Verdict::Inconclusive);
    }

    /// The independent measurement on sh010 (160x90): full set 2.48/spp at 31.8
    /// ms per spp, Facade 8.5e-4 + 0.44/spp at 4.1 ms per spp, so about 40x at relMSE
    /// 1e-2 on render time alone. The model must give that figure from those inputs.
    #[test]
    fn equal_error_reproduces_the_render_time_ratio() {
        let mut f = frame(0.005);
        f.reference.prepare_core_s = 0.0;
        f.facade.as_mut().unwrap().prepare_core_s = 0.0;
        let production = Production {
            width: 160,
            height: 90,
            spp: Spp::new(248).unwrap(),
        };
        let e = equal_error(&[f], &production, 8.5e-4).unwrap();
        assert!((e.target_relmse - 0.01).abs() < 1e-9, "{}", e.target_relmse);
        let speedup = e.full_core_s / e.facade_core_s;
        let expected = (2.48 * 31.8) / (0.44 * 4.1) * (0.01 - 8.5e-4) / 0.01;
        assert!(
            (speedup - expected).abs() < 1e-6 * expected,
            "{speedup} vs {expected}"
        );
        assert!((35.0..45.0).contains(&speedup), "{speedup}");
        // Below the bias floor there is no speedup, and the note says why.
        let err = equal_error(&[frame(0.005)], &production, 0.02).unwrap_err();
        assert!(err.contains("bias"), "{err}");
    }

    use crate::settings::Spp;
}

/// The interval's coverage on real renders: the estimate's own unit test checks it on
/// Gaussian noise, but Monte Carlo noise is heavy-tailed (a few paths that find the light
/// carry most of a dim pixel's value), so the bootstrap is checked here on path-traced
/// pictures whose bias is known.
#[cfg(test)]
mod known_bias {
    use crate::estimate::{self, Halves, RELMSE_EPSILON};
    use crate::render::{self, Prepared, RenderSettings};
    use crate::scene::{self, Camera, Scene};
    use crate::settings::Spp;
    use std::path::Path;

    /// `scene` seen by `camera` at `spp` samples per pixel, all cores.
    fn render(scene: &Scene, camera: &Camera, spp: u32, seed: u64) -> Vec<[f32; 4]> {
        let prepared = Prepared::at(scene, camera.clone());
        let settings = RenderSettings {
            spp: Spp::new(spp).expect("spp > 0"),
            seed,
            ..Default::default()
        };
        render::render(&prepared, &settings)
            .expect("the Cornell box renders")
            .0
            .rgba
    }

    /// A stand-in Facade with a known bias: the Cornell box with its light `k` times as
    /// bright. Its only emitter is the light (no environment, no sun), so the expected
    /// image is exactly `k` times the reference's and the bias relMSE is
    /// `(k-1)^2 T^2 / (T^2 + eps)` averaged over pixels and channels, T the expected image
    /// (from a render at 1024 spp: with 2048 the figure moves by 0.05%). Over 20 seeds, each
    /// a reference and a "Facade" render in independent halves, the 95% interval covers
    /// the truth at least 18 times and the estimates average within 25% of it; the
    /// unscaled scene against the reference gets an interval around 0 as often.
    ///
    /// This test found the estimator's first-order error: with the reference's own mean
    /// (Ra + Rb) / 2 as the relMSE denominator it read +14% (18/20 covered), because the
    /// denominator's noise is in the numerator's factors too (to first order
    /// `4 (k-1) T^2 Var(R) / (T^2 + eps)^2`; -7% with k = 0.9). The denominator now comes
    /// from a third, independent reference stream `rc`, as the validation renders make it.
    #[test]
    fn the_interval_covers_the_bias_of_a_scaled_light_on_real_renders() {
        const SIZE: u32 = 48;
        const TRUTH_SPP: u32 = 1024;
        const REFERENCE_HALF_SPP: u32 = 128;
        const TEST_HALF_SPP: u32 = 32;
        const SEEDS: u64 = 20;
        let k = 1.1f32;

        let start = std::time::Instant::now();
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/cornell-box/scene.yaml");
        let base = scene::load_file(&path).expect("the Cornell box loads");
        assert!(
            base.environment.is_none() && base.sun.is_none() && base.facade.is_none(),
            "the Cornell box must have no light but its emitters for the bias to be known"
        );
        let mut camera = base.cameras[0].clone();
        (camera.width, camera.height) = (SIZE, SIZE);
        let mut scaled = base.clone();
        let emitters = scaled
            .meshes
            .iter_mut()
            .filter_map(|m| m.emission.as_mut())
            .map(|e| *e *= k)
            .count();
        assert!(emitters > 0, "the Cornell box has a light");

        let (w, h) = (camera.width, camera.height);
        let mask = vec![true; (w * h) as usize];
        let expected = render(&base, &camera, TRUTH_SPP, u64::MAX);
        let kk = (k as f64 - 1.0).powi(2);
        let truth = expected
            .iter()
            .flat_map(|p| p[..3].iter())
            .map(|&t| {
                let t = t as f64;
                kk * t * t / (t * t + RELMSE_EPSILON)
            })
            .sum::<f64>()
            / (3 * expected.len()) as f64;

        let (mut covered, mut covered_zero, mut sum, mut sum_zero) = (0, 0, 0.0, 0.0);
        let mut misses = Vec::new();
        for trial in 0..SEEDS {
            // Six renders per trial, every one with a seed of its own.
            let seed = |role: u64| 1_000 + 8 * trial + role;
            let (ra, rb, rc) = (
                render(&base, &camera, REFERENCE_HALF_SPP, seed(0)),
                render(&base, &camera, REFERENCE_HALF_SPP, seed(1)),
                render(&base, &camera, REFERENCE_HALF_SPP, seed(6)),
            );
            let (fa, fb) = (
                render(&scaled, &camera, TEST_HALF_SPP, seed(2)),
                render(&scaled, &camera, TEST_HALF_SPP, seed(3)),
            );
            let (ua, ub) = (
                render(&base, &camera, TEST_HALF_SPP, seed(4)),
                render(&base, &camera, TEST_HALF_SPP, seed(5)),
            );
            let reference = Halves { a: &ra, b: &rb };
            let blocks =
                estimate::bias_blocks(Halves { a: &fa, b: &fb }, reference, &rc, w, h, &mask);
            let e = estimate::bootstrap_mean(&[blocks], trial).expect("pixels were measured");
            let unbiased =
                estimate::bias_blocks(Halves { a: &ua, b: &ub }, reference, &rc, w, h, &mask);
            let z = estimate::bootstrap_mean(&[unbiased], trial).expect("pixels were measured");
            let line = format!(
                "seed {trial:2}: bias {:.3e} [{:.3e}, {:.3e}]; unbiased {:.3e} [{:.3e}, {:.3e}]",
                e.value, e.ci95.lo, e.ci95.hi, z.value, z.ci95.lo, z.ci95.hi
            );
            eprintln!("{line}");
            if e.ci95.lo <= truth && truth <= e.ci95.hi {
                covered += 1;
            } else {
                misses.push(trial);
            }
            covered_zero += (z.ci95.lo <= 0.0 && 0.0 <= z.ci95.hi) as u32;
            sum += e.value;
            sum_zero += z.value;
        }
        let mean = sum / SEEDS as f64;
        eprintln!(
            "{w}x{h}, reference 2x{REFERENCE_HALF_SPP} spp, test 2x{TEST_HALF_SPP} spp, truth \
             from {TRUTH_SPP} spp: truth {truth:.4e}; covered {covered}/{SEEDS} (missed seeds \
             {misses:?}); mean estimate {mean:.4e} ({:+.1}%); 0 covered {covered_zero}/{SEEDS}, \
             mean unbiased estimate {:.2e}; {:.1} s",
            100.0 * (mean / truth - 1.0),
            sum_zero / SEEDS as f64,
            start.elapsed().as_secs_f64()
        );
        assert!(
            covered >= 18,
            "covered the truth {truth:.4e} {covered}/{SEEDS} times"
        );
        assert!(covered_zero >= 18, "covered 0 {covered_zero}/{SEEDS} times");
        assert!(
            (mean - truth).abs() < 0.25 * truth,
            "mean estimate {mean:.4e} vs truth {truth:.4e}"
        );
    }
}
