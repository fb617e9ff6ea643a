//! `facade report OUTPUT` (the report rebuilt from the cache, without rendering) and
//! `facade report --compare RUN_A RUN_B` (cost and error deltas).

use super::Result;
use super::run::{RunRecord, read_json};
use super::task::run_stored;
use crate::cache::Cache;
use crate::error::{FileLoc, InputError};
use crate::exec::runner::Commit;
use crate::exec::tasks::Scenes;
use crate::report::summary::Report;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// `facade report OUTPUT`: runs the run's report task again from the cached metrics and
/// copies it to OUTPUT/report/. The new entry replaces the cached one only once it is
/// whole: if the rebuild fails, the cache keeps the old report.
pub(crate) fn rebuild_report(output: &Path) -> Result<PathBuf> {
    let run = RunRecord::read(output)?;
    // A run writing into the folder would race this copy (and the reverse).
    let _output_lock = super::run::lock_output(output)?;
    let key = run.report_key().ok_or_else(|| {
        InputError::new(
            FileLoc::file_only(&output.join("run.json")),
            "the run has no report task",
        )
    })?;
    let cache = Cache::open(&run.cache)?;
    let _lock = cache.lock()?;
    // From the cache alone: the sequence and its set need not exist any more.
    run_stored(&cache, &Scenes::default(), key, 0, Commit::Replace)?;
    let dir = output.join("report");
    cache.copy_outputs_to(&key, &dir)?;
    Ok(dir)
}

fn read_report(run: &Path) -> Result<Report> {
    read_json(
        &run.join("report/report.json"),
        "is this a run's output folder?",
    )
}

/// `x -> y (+d)` with `p` decimals, `-` for a missing figure.
fn delta(x: Option<f64>, y: Option<f64>, p: usize) -> String {
    match (x, y) {
        (Some(x), Some(y)) => format!("{x:.p$} -> {y:.p$} ({:+.p$})", y - x),
        (x, y) => format!(
            "{} -> {}",
            x.map_or("-".into(), |v| format!("{v:.p$}")),
            y.map_or("-".into(), |v| format!("{v:.p$}"))
        ),
    }
}

/// `facade report --compare RUN_A RUN_B`: per-shot cost and error deltas.
pub(crate) fn compare_reports(a: &Path, b: &Path) -> Result<String> {
    let (ra, rb) = (read_report(a)?, read_report(b)?);
    let mut s = String::new();
    let _ = writeln!(s, "{} vs {}", a.display(), b.display());
    let (ta, tb) = (&ra.totals, &rb.totals);
    let _ = writeln!(
        s,
        "total with the full set  {} core-s",
        delta(
            Some(ta.projected_cost_full_core_s),
            Some(tb.projected_cost_full_core_s),
            1
        )
    );
    let _ = writeln!(
        s,
        "total with Facades       {} core-s",
        delta(
            Some(ta.projected_cost_with_facades_core_s),
            Some(tb.projected_cost_with_facades_core_s),
            1
        )
    );
    let _ = writeln!(
        s,
        "savings                  {} %",
        delta(Some(ta.savings_percent), Some(tb.savings_percent), 1)
    );
    for sa in &ra.shots {
        match rb.shots.iter().find(|x| x.name == sa.name) {
            None => {
                let _ = writeln!(s, "{}: only in {}", sa.name, a.display());
            }
            Some(sb) => {
                let (ma, mb) = (&sa.metrics, &sb.metrics);
                let _ = writeln!(
                    s,
                    "{}: cost/frame Facade {} core-s, full {} core-s, savings {} %, bias {}",
                    sa.name,
                    delta(
                        ma.cost_per_frame_facade_core_s,
                        mb.cost_per_frame_facade_core_s,
                        3
                    ),
                    delta(
                        Some(ma.cost_per_frame_full_core_s),
                        Some(mb.cost_per_frame_full_core_s),
                        3
                    ),
                    delta(ma.savings_percent, mb.savings_percent, 1),
                    delta(ma.bias_relmse, mb.bias_relmse, 4)
                );
            }
        }
    }
    for sb in &rb.shots {
        if !ra.shots.iter().any(|x| x.name == sb.name) {
            let _ = writeln!(s, "{}: only in {}", sb.name, b.display());
        }
    }
    Ok(s)
}
