//! The sequence report: per-shot cost with and without its Facade, and the error it
//! costs. [`build`] makes the [`Report`] from the shots' metrics; `report.json` (schema in
//! docs/orchestrator.md) is its serialisation and reads back into it; [`markdown`] and
//! [`csv`] are its other forms.

use super::metrics::{ShotMetrics, Verdict};
use crate::plan::{ReportParams, SweepMetrics};
use crate::settings::FacadeSettings;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::fmt::Write as _;

#[derive(Debug, Clone, Serialize, Deserialize)]
pub(crate) struct ReportShotRow {
    pub name: String,
    pub facade: Option<String>,
    #[serde(flatten)]
    pub metrics: ShotMetrics,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
pub(crate) struct FacadeRow {
    pub name: String,
    pub at: [f64; 3],
    pub auto: bool,
    pub shots: Vec<String>,
    pub reasons: Vec<String>,
    pub build_cost_core_s: Option<f64>,
    /// The settings it was built with: chosen by its selection, or as planned.
    pub settings: Option<FacadeSettings>,
    /// For an automatic Facade whose settings were selected: why, and what failed.
    pub selection: Option<Selection>,
}

/// What the report shows of a Facade's selection (`selection.json` of its task).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub(crate) struct Selection {
    pub why: String,
    pub candidates: usize,
    /// The most expensive candidate cheaper than the chosen one, which failed.
    pub next_cheaper_failed: Option<FailedCandidate>,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
pub(crate) struct FailedCandidate {
    pub settings: FacadeSettings,
    pub cost_core_s: f64,
    pub bias_relmse_hi: Option<f64>,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
pub(crate) struct Totals {
    pub projected_cost_full_core_s: f64,
    pub projected_cost_with_facades_core_s: f64,
    pub savings_percent: f64,
    pub savings_core_hours: f64,
    /// From `run.price_per_core_hour` in the config, when set.
    pub price_per_core_hour: Option<f64>,
    pub savings_price: Option<f64>,
    /// The largest upper end of a shot's bias interval (what a Facade costs, noise
    /// removed, 95%).
    pub worst_bias_relmse_hi: Option<f64>,
    pub shots_over_budget: Vec<String>,
    pub shots_inconclusive: Vec<String>,
    pub shots_without_savings: Vec<String>,
}

/// One point of a sweep for one shot: a Facade's settings and a production spp, what a
/// frame costs with it and what error it leaves.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub(crate) struct SweepRow {
    pub shot: String,
    /// The swept Facade.
    pub facade: String,
    pub settings: FacadeSettings,
    /// Production samples per pixel the point is projected to.
    pub render_spp: u32,
    /// Per production frame with this Facade, plus its build amortised over the frames
    /// of every shot it serves.
    pub cost_core_s: f64,
    pub bias_relmse_ci95: Option<[f64; 2]>,
    /// The error a production frame at `render_spp` has, at worst: the bias's upper end
    /// plus the Facade render's noise at that spp. What the front trades against cost.
    pub error_relmse_hi: Option<f64>,
    pub verdict: Option<Verdict>,
    /// On the shot's Pareto front: no other point is as cheap and as accurate.
    pub pareto: bool,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
pub(crate) struct Report {
    pub sequence: String,
    pub totals: Totals,
    pub facades: Vec<FacadeRow>,
    pub shots: Vec<ReportShotRow>,
    /// Every sweep point (empty without a `sweep:`).
    #[serde(default)]
    pub sweep: Vec<SweepRow>,
    /// Which figures are measured and which are projected.
    pub notes: Vec<String>,
}

/// A sweep's points from their metrics: one row per (point, render spp), the Pareto front
/// marked per shot.
pub(crate) fn sweep_rows(
    p: &ReportParams,
    points: Vec<(SweepMetrics, ShotMetrics)>,
) -> Vec<SweepRow> {
    let mut rows = Vec::new();
    for (s, m) in points {
        let spps: Vec<u32> = if p.sweep_render_spp.is_empty() {
            vec![m.production.spp.get()]
        } else {
            p.sweep_render_spp.iter().map(|n| n.get()).collect()
        };
        let noise_per_spp = {
            let v: Vec<f64> = m
                .validated
                .iter()
                .filter_map(|f| Some(f.facade.as_ref()?.noise_relmse_per_spp))
                .collect();
            (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64)
        };
        for spp in spps {
            let Some(model) = m.cost_model_facade else {
                continue;
            };
            let frame = model.frame_core_s(m.production.pixels(), spp as f64);
            let share = m.facade_share_core_s.unwrap_or(0.0) / m.frames.max(1) as f64;
            rows.push(SweepRow {
                shot: s.shot.clone(),
                facade: s.facade.clone(),
                settings: s.settings,
                render_spp: spp,
                cost_core_s: frame + share,
                bias_relmse_ci95: m.bias_relmse_ci95,
                error_relmse_hi: m
                    .bias_relmse_ci95
                    .zip(noise_per_spp)
                    .map(|(ci, v)| ci[1] + v / spp as f64),
                verdict: m.verdict,
                pareto: false,
            });
        }
    }
    // The front: a point no other point of its shot beats on both axes.
    let dominated: Vec<bool> = rows
        .iter()
        .map(|r| {
            let Some(e) = r.error_relmse_hi else {
                return true;
            };
            rows.iter().any(|q| {
                q.shot == r.shot
                    && q.error_relmse_hi.is_some_and(|qe| {
                        qe <= e
                            && q.cost_core_s <= r.cost_core_s
                            && (qe < e || q.cost_core_s < r.cost_core_s)
                    })
            })
        })
        .collect();
    for (r, d) in rows.iter_mut().zip(dominated) {
        r.pareto = !d;
    }
    rows
}

/// The report of a sequence from its shots' metrics, in the order of `p.shots`.
pub(crate) fn build(
    p: &ReportParams,
    metrics: Vec<ShotMetrics>,
    sweep: Vec<SweepRow>,
    selections: &BTreeMap<String, (FacadeSettings, Selection)>,
) -> Report {
    let shots: Vec<ReportShotRow> = p
        .shots
        .iter()
        .zip(metrics)
        .map(|(s, m)| ReportShotRow {
            name: s.name.clone(),
            facade: s.facade.clone(),
            metrics: m,
        })
        .collect();
    let full: f64 = shots
        .iter()
        .map(|s| s.metrics.projected_cost_full_core_s)
        .sum();
    let mut with = 0.0;
    for s in &shots {
        with += s
            .metrics
            .projected_cost_facade_core_s
            .unwrap_or(s.metrics.projected_cost_full_core_s);
    }
    let facades = p
        .facades
        .iter()
        .map(|f| FacadeRow {
            name: f.facade.clone(),
            at: f.at,
            auto: f.auto,
            shots: f.shots.clone(),
            reasons: f.reasons.clone(),
            build_cost_core_s: shots
                .iter()
                .find(|s| s.facade.as_deref() == Some(f.facade.as_str()))
                .and_then(|s| s.metrics.facade_build_core_s),
            settings: selections
                .get(&f.facade)
                .map(|(s, _)| *s)
                .or_else(|| p.facade_settings.get(&f.facade).copied()),
            selection: selections.get(&f.facade).map(|(_, s)| s.clone()),
        })
        .collect();
    Report {
        sequence: p.sequence.clone(),
        totals: Totals {
            projected_cost_full_core_s: full,
            projected_cost_with_facades_core_s: with,
            savings_percent: 100.0 * (1.0 - with / full.max(1e-12)),
            savings_core_hours: (full - with) / 3600.0,
            price_per_core_hour: p.price_per_core_hour,
            savings_price: p.price_per_core_hour.map(|c| c * (full - with) / 3600.0),
            worst_bias_relmse_hi: shots.iter().filter_map(|s| Some(s.metrics.bias_relmse_ci95?[1])).fold(None, |a: Option<f64>, e| Some(a.map_or(e, |a| a.max(e)))),
            shots_over_budget: with_verdict(&shots, Verdict::Over),
            shots_inconclusive: with_verdict(&shots, Verdict::Inconclusive),
            shots_without_savings: shots.iter().filter(|s| s.metrics.savings_percent.is_some_and(|v| v <= 0.0)).map(|s| s.name.clone()).collect(),
        },
        facades,
        shots,
        sweep,
        notes: vec![
            "Error: each validated frame's full-set reference and Facade render are rendered in rounds until each one's noise is a tenth of the budget (or validate.max_spp). Bias is the Facade's relMSE against the reference with noise removed (cross-product of independent halves), its 95% interval a bootstrap over 8x8-pixel blocks; verdict: within if the interval's top is within the budget, over if its bottom is over, else inconclusive (docs/measurement.md).".into(),
            "Cost: per frame = fixed (scene assembly, BVH, light tables, measured) + pixels x spp x CPU seconds per sample (measured in the validation renders), at the shot's production resolution and spp; per shot, that times its frames plus its share of its Facade's build (every build task's CPU, per-thread clocks).".into(),
            "Equal-error speedup: the full set's cost per production frame over the Facade's, at the relMSE the full set reaches at production spp; the Facade needs spp for that noise after its bias bound.".into(),
        ],
    }
}

fn with_verdict(shots: &[ReportShotRow], v: Verdict) -> Vec<String> {
    shots
        .iter()
        .filter(|s| s.metrics.verdict == Some(v))
        .map(|s| s.name.clone())
        .collect()
}

/// A bias with its interval as a reader should take it: never a bare 0 (an estimate
/// below what the noise resolves reads as an upper bound).
pub(crate) fn bias_text(m: &ShotMetrics) -> Option<String> {
    let [lo, hi] = m.bias_relmse_ci95?;
    let v = m.bias_relmse?;
    Some(if lo <= 0.0 || v <= 0.0 {
        format!("<= {hi:.1e}")
    } else {
        format!("{v:.1e} [{lo:.1e}, {hi:.1e}]")
    })
}

fn opt(v: Option<f64>, f: impl Fn(f64) -> String) -> String {
    v.map_or("-".into(), f)
}

/// A shot's figures as every report shows them, `missing` for an absent one: production
/// settings, cost per frame full and with the Facade, projected cost full and with it,
/// equal-error speedup, bias (95%), noise, FLIP.
pub(super) fn shot_figures(m: &ShotMetrics, missing: &str) -> [String; 9] {
    let opt = |v: Option<f64>, f: &dyn Fn(f64) -> String| v.map_or(missing.to_string(), f);
    let p = &m.production;
    [
        format!("{}x{} {} spp", p.width, p.height, p.spp),
        format!("{:.3}", m.cost_per_frame_full_core_s),
        opt(m.cost_per_frame_facade_core_s, &|v| format!("{v:.3}")),
        format!("{:.1}", m.projected_cost_full_core_s),
        opt(m.projected_cost_facade_core_s, &|v| format!("{v:.1}")),
        opt(m.equal_error_speedup, &|v| format!("{v:.1}x")),
        bias_text(m).unwrap_or(missing.to_string()),
        opt(m.noise_relmse, &|v| format!("{v:.1e}")),
        opt(m.flip, &|v| format!("{v:.3}")),
    ]
}

pub(crate) fn markdown(r: &Report) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "# {}\n", r.sequence);
    let t = &r.totals;
    let _ = writeln!(
        s,
        "Projected cost at production settings: {:.1} core-s with the full set, {:.1} core-s with Facades ({:.1}% saved). Worst Facade bias (relMSE, noise removed, upper end of 95%): {}.\n",
        t.projected_cost_full_core_s,
        t.projected_cost_with_facades_core_s,
        t.savings_percent,
        opt(t.worst_bias_relmse_hi, |e| format!("{e:.2e}"))
    );
    if !t.shots_without_savings.is_empty() {
        let _ = writeln!(
            s,
            "**The Facade does not pay off for:** {}.\n",
            t.shots_without_savings.join(", ")
        );
    }
    if !t.shots_over_budget.is_empty() {
        let _ = writeln!(
            s,
            "**Over the error budget:** {}.\n",
            t.shots_over_budget.join(", ")
        );
    }
    if !t.shots_inconclusive.is_empty() {
        let _ = writeln!(
            s,
            "**Inconclusive (see each shot's reason):** {}.\n",
            t.shots_inconclusive.join(", ")
        );
    }
    let _ = writeln!(
        s,
        "| shot | Facade | mode | frames | production | core-s/frame full | core-s/frame Facade | projected full | projected Facade | savings | equal-error speedup | bias (relMSE, 95%) | noise | FLIP | verdict |"
    );
    let _ = writeln!(
        s,
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"
    );
    for sh in &r.shots {
        let m = &sh.metrics;
        let [
            production,
            full,
            facade,
            projected_full,
            projected_facade,
            speedup,
            bias,
            noise,
            flip,
        ] = shot_figures(m, "-");
        let _ = writeln!(
            s,
            "| {} | {} | {:?} | {} | {production} | {full} | {facade} | {projected_full} | {projected_facade} | {} | {speedup} | {bias} | {noise} | {flip} | {} |",
            sh.name,
            sh.facade.as_deref().unwrap_or("none"),
            m.mode,
            m.frames,
            opt(m.savings_percent, |v| format!("{v:.1}%")),
            match m.verdict {
                Some(Verdict::Over) => format!("**over** {:.0e}", m.error_budget),
                Some(v) => format!("{} {:.0e}", v.name(), m.error_budget),
                None => "-".into(),
            }
        );
    }
    let _ = writeln!(s);
    for sh in &r.shots {
        let m = &sh.metrics;
        if let Some(why) = &m.verdict_reason {
            let _ = writeln!(s, "- **{}**: {}.", sh.name, why);
        }
        if let Some(note) = &m.equal_error_note {
            let _ = writeln!(s, "  - equal-error speedup: {note}.");
        }
    }
    if !r.sweep.is_empty() {
        let _ = writeln!(
            s,
            "\n## Sweep\n\nPer point: cost per production frame (plus the build amortised) and the error a production frame has at worst (bias's upper end + the Facade render's noise at that spp). **Bold**: on the shot's Pareto front.\n"
        );
        let _ = writeln!(
            s,
            "| shot | resolution | capture spp | mesh | discontinuity | render spp | core-s/frame | bias (95%) | error (upper) | verdict |"
        );
        let _ = writeln!(
            s,
            "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"
        );
        for p in &r.sweep {
            let b = if p.pareto { "**" } else { "" };
            let _ = writeln!(
                s,
                "| {b}{}{b} | {} | {} | {} | {} | {} | {b}{:.3}{b} | {} | {b}{}{b} | {} |",
                p.shot,
                p.settings.capture.resolution,
                p.settings.capture.spp,
                p.settings.mesh.mode,
                p.settings.mesh.discontinuity,
                p.render_spp,
                p.cost_core_s,
                p.bias_relmse_ci95
                    .map_or("-".into(), |c| format!("[{:.1e}, {:.1e}]", c[0], c[1])),
                opt(p.error_relmse_hi, |e| format!("{e:.2e}")),
                p.verdict.map_or("-", |v| v.name())
            );
        }
    }
    let _ = writeln!(s, "\n## Facades\n");
    for f in &r.facades {
        let _ = writeln!(
            s,
            "- **{}** at ({:.3}, {:.3}, {:.3}){}, build {} core-s, serves {}",
            f.name,
            f.at[0],
            f.at[1],
            f.at[2],
            if f.auto { " (auto)" } else { "" },
            opt(f.build_cost_core_s, |v| format!("{v:.1}")),
            f.shots.join(", ")
        );
        for reason in &f.reasons {
            let _ = writeln!(s, "  - {reason}");
        }
        if let Some(st) = &f.settings {
            let _ = writeln!(
                s,
                "  - settings: resolution {}, tiles {}, capture spp {}, mesh {}, {}",
                st.capture.resolution,
                st.capture.tiles,
                st.capture.spp,
                st.mesh.mode,
                st.mesh.discontinuity
            );
        }
        if let Some(sel) = &f.selection {
            let _ = writeln!(s, "  - selected: {}", sel.why);
            if let Some(c) = &sel.next_cheaper_failed {
                let _ = writeln!(
                    s,
                    "  - next cheaper candidate (resolution {}, capture spp {}, {:.1} core-s) failed: bias up to {}",
                    c.settings.capture.resolution,
                    c.settings.capture.spp,
                    c.cost_core_s,
                    opt(c.bias_relmse_hi, |e| format!("{e:.2e}"))
                );
            }
        }
    }
    let _ = writeln!(s);
    for n in &r.notes {
        let _ = writeln!(s, "_{n}_\n");
    }
    s
}

/// `sweep.csv`: one row per sweep point.
pub(crate) fn sweep_csv(r: &Report) -> String {
    let mut s = String::from(
        "shot,facade,resolution,capture_spp,mesh,discontinuity,render_spp,cost_core_s,bias_relmse_ci95_lo,bias_relmse_ci95_hi,error_relmse_hi,verdict,pareto\n",
    );
    let o = |v: Option<f64>| v.map_or(String::new(), |v| format!("{v}"));
    for p in &r.sweep {
        let _ = writeln!(
            s,
            "{},{},{},{},{},{},{},{},{},{},{},{},{}",
            csv_field(&p.shot),
            csv_field(&p.facade),
            p.settings.capture.resolution,
            p.settings.capture.spp,
            p.settings.mesh.mode,
            p.settings.mesh.discontinuity,
            p.render_spp,
            p.cost_core_s,
            o(p.bias_relmse_ci95.map(|c| c[0])),
            o(p.bias_relmse_ci95.map(|c| c[1])),
            o(p.error_relmse_hi),
            p.verdict.map_or("", |v| v.name()),
            p.pareto
        );
    }
    s
}

fn csv_field(s: &str) -> String {
    if s.contains([',', '"', '\n']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

pub(crate) fn csv(r: &Report) -> String {
    let mut s = String::from(
        "shot,facade,mode,frames,production_width,production_height,production_spp,cost_per_frame_full_core_s,cost_per_frame_facade_core_s,projected_cost_full_core_s,projected_cost_facade_core_s,savings_percent,equal_error_speedup,bias_relmse,bias_relmse_ci95_lo,bias_relmse_ci95_hi,noise_relmse,error_relmse,flip,error_budget,verdict\n",
    );
    let o = |v: Option<f64>| v.map_or(String::new(), |v| format!("{v}"));
    for sh in &r.shots {
        let m = &sh.metrics;
        let _ = writeln!(
            s,
            "{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}",
            csv_field(&sh.name),
            csv_field(sh.facade.as_deref().unwrap_or("")),
            format!("{:?}", m.mode).to_lowercase(),
            m.frames,
            m.production.width,
            m.production.height,
            m.production.spp,
            m.cost_per_frame_full_core_s,
            o(m.cost_per_frame_facade_core_s),
            m.projected_cost_full_core_s,
            o(m.projected_cost_facade_core_s),
            o(m.savings_percent),
            o(m.equal_error_speedup),
            o(m.bias_relmse),
            o(m.bias_relmse_ci95.map(|c| c[0])),
            o(m.bias_relmse_ci95.map(|c| c[1])),
            o(m.noise_relmse),
            o(m.error_relmse),
            o(m.flip),
            m.error_budget,
            m.verdict.map_or("", |v| v.name())
        );
    }
    s
}
