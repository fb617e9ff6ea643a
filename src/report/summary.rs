//! The sequence report: per-shot cost with and without its Facade, and the error it
//! costs. [`build`] makes the [`Report`] from the shots' metrics; `report.json` (schema in
//! docs/orchestrator.md) is its serialisation and reads back into it; [`markdown`] and
//! [`csv`] are its other forms.

use super::metrics::ShotMetrics;
use crate::plan::ReportParams;
use serde::{Deserialize, Serialize};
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
    /// The largest bias (what a Facade costs, noise removed) over the shots.
    pub worst_bias_relmse: Option<f64>,
    pub shots_over_budget: Vec<String>,
    pub shots_without_savings: Vec<String>,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
pub(crate) struct Report {
    pub sequence: String,
    pub totals: Totals,
    pub facades: Vec<FacadeRow>,
    pub shots: Vec<ReportShotRow>,
    /// Which figures are measured and which are projected.
    pub notes: Vec<String>,
}

/// The report of a sequence from its shots' metrics, in the order of `p.shots`.
pub(crate) fn build(p: &ReportParams, metrics: Vec<ShotMetrics>) -> Report {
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
            worst_bias_relmse: shots.iter().filter_map(|s| s.metrics.bias_relmse).fold(None, |a: Option<f64>, e| Some(a.map_or(e, |a| a.max(e)))),
            shots_over_budget: shots.iter().filter(|s| s.metrics.within_budget == Some(false)).map(|s| s.name.clone()).collect(),
            shots_without_savings: shots.iter().filter(|s| s.metrics.savings_percent.is_some_and(|v| v <= 0.0)).map(|s| s.name.clone()).collect(),
        },
        facades,
        shots,
        notes: vec![
            "Measured: CPU seconds of each validation render and of every task that built a Facade (per-thread clocks), error of the Facade render against the full-set render.".into(),
            "Projected: cost per frame (the mean of the validated frames, at validation resolution and spp) times the shot's frame count, plus the shot's share of its Facade's build.".into(),
        ],
    }
}

fn opt(v: Option<f64>, f: impl Fn(f64) -> String) -> String {
    v.map_or("-".into(), f)
}

/// A shot's figures as every report shows them, `missing` for an absent one: cost per
/// frame full and with the Facade, projected cost full and with it, bias, noise.
pub(super) fn shot_figures(m: &ShotMetrics, missing: &str) -> [String; 6] {
    let opt = |v: Option<f64>, f: &dyn Fn(f64) -> String| v.map_or(missing.to_string(), f);
    [
        format!("{:.3}", m.cost_per_frame_full_core_s),
        opt(m.cost_per_frame_facade_core_s, &|v| format!("{v:.3}")),
        format!("{:.1}", m.projected_cost_full_core_s),
        opt(m.projected_cost_facade_core_s, &|v| format!("{v:.1}")),
        opt(m.bias_relmse, &|v| format!("{v:.2e}")),
        opt(m.noise_relmse, &|v| format!("{v:.2e}")),
    ]
}

pub(crate) fn markdown(r: &Report) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "# {}\n", r.sequence);
    let t = &r.totals;
    let _ = writeln!(
        s,
        "Projected cost: {:.1} core-s with the full set, {:.1} core-s with Facades ({:.1}% saved). Worst Facade bias (relMSE, noise removed): {}.\n",
        t.projected_cost_full_core_s,
        t.projected_cost_with_facades_core_s,
        t.savings_percent,
        opt(t.worst_bias_relmse, |e| format!("{e:.2e}"))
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
    let _ = writeln!(
        s,
        "| shot | Facade | mode | frames | core-s/frame full | core-s/frame Facade | projected full | projected Facade | savings | bias (relMSE) | noise (relMSE) | budget |"
    );
    let _ = writeln!(
        s,
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"
    );
    for sh in &r.shots {
        let m = &sh.metrics;
        let [full, facade, projected_full, projected_facade, bias, noise] = shot_figures(m, "-");
        let _ = writeln!(
            s,
            "| {} | {} | {:?} | {} | {full} | {facade} | {projected_full} | {projected_facade} | {} | {bias} | {noise} | {} |",
            sh.name,
            sh.facade.as_deref().unwrap_or("none"),
            m.mode,
            m.frames,
            opt(m.savings_percent, |v| format!("{v:.1}%")),
            match m.within_budget {
                Some(true) => format!("within {:.0e}", m.error_budget),
                Some(false) => format!("**over** {:.0e}", m.error_budget),
                None => "-".into(),
            }
        );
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
    }
    let _ = writeln!(s);
    for n in &r.notes {
        let _ = writeln!(s, "_{n}_\n");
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
        "shot,facade,mode,frames,cost_per_frame_full_core_s,cost_per_frame_facade_core_s,projected_cost_full_core_s,projected_cost_facade_core_s,savings_percent,bias_relmse,noise_relmse,error_relmse,error_budget,within_budget\n",
    );
    let o = |v: Option<f64>| v.map_or(String::new(), |v| format!("{v}"));
    for sh in &r.shots {
        let m = &sh.metrics;
        let _ = writeln!(
            s,
            "{},{},{},{},{},{},{},{},{},{},{},{},{},{}",
            csv_field(&sh.name),
            csv_field(sh.facade.as_deref().unwrap_or("")),
            format!("{:?}", m.mode).to_lowercase(),
            m.frames,
            m.cost_per_frame_full_core_s,
            o(m.cost_per_frame_facade_core_s),
            m.projected_cost_full_core_s,
            o(m.projected_cost_facade_core_s),
            o(m.savings_percent),
            o(m.bias_relmse),
            o(m.noise_relmse),
            o(m.error_relmse),
            m.error_budget,
            m.within_budget.map_or(String::new(), |b| b.to_string())
        );
    }
    s
}
