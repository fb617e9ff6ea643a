//! facade_select: an automatic Facade's settings, chosen from its candidates' measured
//! metrics: the coarsest candidate whose bias interval is within the budget of every
//! shot the Facade serves. Outputs the chosen candidate's `asset/` (the shots' renders
//! read it as they read a facade_asset's) and `selection.json` (why).
//!
//! The candidates come coarsest first (`plan::candidates`), which is cheapest first by
//! construction (fewer capture samples, texels and tasks). Measured costs would rank
//! them too, but CPU times vary from run to run, and two candidates within that noise
//! of each other would be picked at random; the choice decides every render downstream,
//! so it must depend only on deterministic figures: the verdicts.

use super::{Outcome, Result, TaskError, TaskInput, read_json, write_file, write_json};
use crate::error::{IoContext, IoOp};
use crate::plan::TaskKind;
use crate::report::metrics::{ShotMetrics, Verdict};
use crate::settings::FacadeSettings;
use serde::{Deserialize, Serialize};

/// One candidate as the selection saw it.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub(crate) struct Candidate {
    pub settings: FacadeSettings,
    /// Projected cost of every shot the Facade serves with this candidate, its build
    /// included (core-s).
    pub cost_core_s: f64,
    /// The largest upper end of a served shot's bias interval.
    pub bias_relmse_hi: Option<f64>,
    /// Whether every served shot's verdict is `within`.
    pub meets_budget: bool,
    pub verdicts: Vec<(String, Option<Verdict>)>,
}

/// `selection.json`, and what the report shows of it.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub(crate) struct Selection {
    pub facade: String,
    pub settings: FacadeSettings,
    pub why: String,
    /// The most expensive candidate cheaper than the chosen one, which failed.
    pub next_cheaper_failed: Option<Candidate>,
    pub candidates: Vec<Candidate>,
}

pub(super) fn run(t: &TaskInput) -> Result<Outcome> {
    let p = t.params.select()?;
    let mut candidates: Vec<Candidate> = p
        .candidates
        .iter()
        .map(|s| Candidate {
            settings: *s,
            cost_core_s: 0.0,
            bias_relmse_hi: None,
            meets_budget: true,
            verdicts: Vec::new(),
        })
        .collect();
    for u in t
        .upstream
        .iter()
        .filter(|u| u.kind == TaskKind::ShotMetrics)
    {
        let mp = u.params.metrics()?;
        let Some(point) = &mp.sweep else { continue };
        let Some(c) = candidates.iter_mut().find(|c| c.settings == point.settings) else {
            continue;
        };
        let m: ShotMetrics = read_json(&t.cache.output(&u.manifest.key, "metrics.json"))?;
        c.cost_core_s += m.projected_cost_facade_core_s.unwrap_or(f64::INFINITY);
        let hi = m.bias_relmse_ci95.map(|ci| ci[1]);
        c.bias_relmse_hi = match (c.bias_relmse_hi, hi) {
            (Some(a), Some(b)) => Some(a.max(b)),
            (a, b) => a.or(b),
        };
        c.meets_budget &= m.verdict == Some(Verdict::Within);
        c.verdicts.push((point.shot.clone(), m.verdict));
    }
    let passing = candidates.iter().position(|c| c.meets_budget);
    let (chosen, why) = match passing {
        Some(k) => {
            let c = &candidates[k];
            (
                c.clone(),
                format!(
                    "the coarsest of {} candidates whose bias is within the budget of every shot it serves ({}; bias at most {:.2e}){}",
                    candidates.len(),
                    p.shots.join(", "),
                    c.bias_relmse_hi.unwrap_or(0.0),
                    if k == 0 {
                        "; it is the coarsest candidate: nothing cheaper was tried"
                    } else {
                        ""
                    }
                ),
            )
        }
        None => {
            let best = candidates
                .iter()
                .min_by(|a, b| {
                    a.bias_relmse_hi
                        .unwrap_or(f64::INFINITY)
                        .total_cmp(&b.bias_relmse_hi.unwrap_or(f64::INFINITY))
                })
                .ok_or_else(|| TaskError::Plan("a selection without candidates".into()))?;
            (
                best.clone(),
                format!(
                    "no candidate meets the budget of every shot; this one has the smallest bias (at most {:.2e}): raise the preset's Facade settings or the budget",
                    best.bias_relmse_hi.unwrap_or(f64::NAN)
                ),
            )
        }
    };
    // The next coarser candidate, which failed (every coarser one did).
    let next_cheaper_failed = passing
        .and_then(|k| k.checked_sub(1))
        .map(|k| candidates[k].clone());
    // The chosen candidate's asset, file by file as its manifest lists them.
    let asset = t
        .upstream
        .iter()
        .filter(|u| u.kind == TaskKind::FacadeAsset)
        .find(|u| {
            u.params
                .asset()
                .is_ok_and(|a| a.settings == chosen.settings)
        })
        .ok_or_else(|| TaskError::Plan("the chosen candidate's asset is not upstream".into()))?;
    for name in asset.manifest.outputs.keys() {
        let src = t.cache.output(&asset.manifest.key, name);
        write_file(
            &t.out.join(name),
            &std::fs::read(&src).io(IoOp::Read, &src)?,
        )?;
    }
    let selection = Selection {
        facade: p.facade.clone(),
        settings: chosen.settings,
        why,
        next_cheaper_failed,
        candidates,
    };
    write_json(&t.out.join("selection.json"), &selection)?;
    Ok(Outcome {
        log: format!(
            "{}: resolution {}, capture spp {}, {}",
            p.facade,
            chosen.settings.capture.resolution,
            chosen.settings.capture.spp,
            selection.why
        ),
        ..Default::default()
    })
}
