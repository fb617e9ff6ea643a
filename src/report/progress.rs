//! Run events -> what a person sees: on a terminal an overall bar (tasks done / total,
//! ETA) and one line per worker; otherwise (farm logs) timestamped lines per task.

use crate::exec::runner::{Event, Status};
use crate::plan::Plan;
use indicatif::{MultiProgress, ProgressBar, ProgressDrawTarget, ProgressStyle};
use std::io::IsTerminal;

pub struct Progress {
    overall: Option<ProgressBar>,
    workers: Vec<ProgressBar>,
    _multi: Option<MultiProgress>,
    plain: bool,
}

fn now() -> String {
    let t = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_secs())
        .unwrap_or(0);
    format!("{:02}:{:02}:{:02}Z", (t / 3600) % 24, (t / 60) % 60, t % 60)
}

impl Progress {
    pub fn new(total: usize, workers: usize) -> Progress {
        if !std::io::stderr().is_terminal() {
            return Progress {
                overall: None,
                workers: Vec::new(),
                _multi: None,
                plain: true,
            };
        }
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
        Progress {
            overall: Some(overall),
            workers,
            _multi: Some(multi),
            plain: false,
        }
    }

    pub fn event(&mut self, plan: &Plan, e: &Event) {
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
                Event::Retrying { task, error } => {
                    eprintln!("[{}] retry  {}: {error}", now(), id(task))
                }
                Event::Failed { task, record } => eprintln!(
                    "[{}] FAILED {}: {}",
                    now(),
                    id(task),
                    record.error.as_deref().unwrap_or("")
                ),
                Event::Skipped { task, because } => {
                    eprintln!("[{}] skip   {} ({because})", now(), id(task))
                }
            }
            return;
        }
        let overall = self.overall.as_ref().unwrap();
        match e {
            Event::Started { task, worker, .. } => {
                if let Some(b) = self.workers.get(*worker) {
                    b.set_message(id(task).to_string());
                }
            }
            Event::Finished { worker, record, .. } => {
                if let Some(b) = self.workers.get(*worker) {
                    b.set_message("idle");
                }
                overall.inc(1);
                if record.status == Status::Failed {
                    overall.set_message("(failures)");
                }
            }
            Event::Cached { .. } | Event::Skipped { .. } | Event::Failed { .. } => overall.inc(1),
            Event::Corrupt { task, why } => overall.println(format!(
                "corrupt cache entry of {}: {why}; rebuilding",
                id(task)
            )),
            Event::Retrying { task, error } => {
                overall.println(format!("retrying {}: {error}", id(task)))
            }
        }
    }

    pub fn finish(&self) {
        for b in &self.workers {
            b.finish_and_clear();
        }
        if let Some(o) = &self.overall {
            o.finish_and_clear();
        }
    }
}
