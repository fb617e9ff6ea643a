//! Run events -> what a person sees: on a terminal an overall bar (tasks done / total,
//! ETA) and one line per worker; otherwise (farm logs) timestamped lines per task. A
//! [`Reporter`] that `cli` hands to the run; the scheduler itself never prints.

use crate::exec::runner::{Event, Reporter};
use crate::plan::Plan;
use indicatif::{MultiProgress, ProgressBar, ProgressDrawTarget, ProgressStyle};
use std::io::IsTerminal;

/// Progress on stderr: bars on a terminal, timestamped lines otherwise.
pub(crate) struct Progress {
    plain: bool,
    /// The bars, from `RunStarted` to `RunFinished` (on a terminal).
    bars: Option<Bars>,
}

struct Bars {
    overall: ProgressBar,
    workers: Vec<ProgressBar>,
    _multi: MultiProgress,
}

fn now() -> String {
    let t = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_secs())
        .unwrap_or(0);
    format!("{:02}:{:02}:{:02}Z", (t / 3600) % 24, (t / 60) % 60, t % 60)
}

impl Default for Progress {
    fn default() -> Self {
        Progress::new()
    }
}

impl Progress {
    pub(crate) fn new() -> Progress {
        Progress {
            plain: !std::io::stderr().is_terminal(),
            bars: None,
        }
    }
}

impl Bars {
    fn new(total: usize, workers: usize) -> Bars {
        let multi = MultiProgress::with_draw_target(ProgressDrawTarget::stderr());
        let overall = multi.add(ProgressBar::new(total as u64));
        overall.set_style(
            ProgressStyle::with_template(
                "tasks [{bar:40}] {pos}/{len}, {elapsed} elapsed, ETA {eta} {msg}",
            )
            .unwrap()
            .progress_chars("=> "),
        );
        let workers = (0..workers)
            .map(|w| {
                let b = multi.add(ProgressBar::new_spinner());
                b.set_style(ProgressStyle::with_template("  worker {prefix}: {msg}").unwrap());
                b.set_prefix(w.to_string());
                b.set_message("idle");
                b
            })
            .collect();
        Bars {
            overall,
            workers,
            _multi: multi,
        }
    }

    fn finish(&self) {
        for b in &self.workers {
            b.finish_and_clear();
        }
        self.overall.finish_and_clear();
    }
}

impl Reporter for Progress {
    fn event(&mut self, plan: &Plan, e: &Event) {
        let id = |i: &usize| plan.tasks[*i].id.as_str();
        if self.plain {
            match e {
                Event::Started {
                    task,
                    worker,
                    attempt,
                } => eprintln!(
                    "[{}] start  {} (worker {worker}, attempt {attempt})",
                    now(),
                    id(task)
                ),
                Event::Finished { task, record, .. } => eprintln!(
                    "[{}] done   {} in {:.2} s ({:.2} CPU s)",
                    now(),
                    id(task),
                    record.wall_seconds,
                    record.cpu_seconds
                ),
                Event::Cached { task, record } => eprintln!(
                    "[{}] cached {}{}",
                    now(),
                    id(task),
                    if record.early_cutoff {
                        " (early cutoff)"
                    } else {
                        ""
                    }
                ),
                Event::Corrupt { task, why } => eprintln!(
                    "[{}] corrupt cache entry of {}: {why}; rebuilding",
                    now(),
                    id(task)
                ),
                Event::Retrying { task, error, .. } => {
                    eprintln!("[{}] retry  {}: {error}", now(), id(task))
                }
                Event::Failed { task, record, .. } => eprintln!(
                    "[{}] FAILED {}: {}",
                    now(),
                    id(task),
                    record.error.as_deref().unwrap_or("")
                ),
                Event::Skipped { task, because } => {
                    eprintln!("[{}] skip   {} ({because})", now(), id(task))
                }
                Event::RunStarted { .. } | Event::RunFinished { .. } => {}
            }
            return;
        }
        match e {
            Event::RunStarted { tasks, workers, .. } => {
                self.bars = Some(Bars::new(*tasks, *workers));
                return;
            }
            Event::RunFinished { .. } => {
                if let Some(b) = self.bars.take() {
                    b.finish();
                }
                return;
            }
            _ => {}
        }
        let Some(bars) = &self.bars else { return };
        let overall = &bars.overall;
        match e {
            Event::RunStarted { .. } | Event::RunFinished { .. } => {}
            Event::Started { task, worker, .. } => {
                if let Some(b) = bars.workers.get(*worker) {
                    b.set_message(id(task).to_string());
                }
            }
            Event::Finished { worker, .. } => {
                if let Some(b) = bars.workers.get(*worker) {
                    b.set_message("idle");
                }
                overall.inc(1);
            }
            Event::Failed { worker, .. } => {
                if let Some(b) = worker.and_then(|w| bars.workers.get(w)) {
                    b.set_message("idle");
                }
                overall.set_message("(failures)");
                overall.inc(1);
            }
            Event::Cached { .. } | Event::Skipped { .. } => overall.inc(1),
            Event::Corrupt { task, why } => overall.println(format!(
                "corrupt cache entry of {}: {why}; rebuilding",
                id(task)
            )),
            Event::Retrying {
                task,
                worker,
                error,
            } => {
                if let Some(b) = bars.workers.get(*worker) {
                    b.set_message("idle");
                }
                overall.println(format!("retrying {}: {error}", id(task)))
            }
        }
    }
}
