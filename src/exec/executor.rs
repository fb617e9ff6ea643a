//! Where tasks run. The dispatcher ([`super::dispatch`]) decides what runs when; an
//! [`Executor`] only runs what it is handed and says how each job ended. Three of them:
//! [`Local`] (worker threads in this process), [`super::process::Process`] (each task a
//! `facade task run` child process) and [`super::slurm::Slurm`] (each task a Slurm job).

use super::runner::{self, Commit, TaskSpec};
use super::tasks::{Scenes, TaskError, Upstream};
use crate::cache::{Cache, EntryManifest};
use crossbeam::channel;
use std::sync::Arc;
use std::time::{Duration, Instant};

/// One attempt at one task, as the dispatcher hands it over.
pub(crate) struct Job {
    /// The task's index in the plan.
    pub task: usize,
    pub attempt: u32,
    pub spec: TaskSpec,
    /// Its upstream entries, already verified (executors in this process use them;
    /// others let `facade task run` read them from the cache).
    pub upstream: Vec<Upstream>,
    pub transitive: Vec<EntryManifest>,
}

/// How a job ended.
#[derive(Debug)]
pub(crate) enum JobEnd {
    /// Its entry is in the cache.
    Done(Box<EntryManifest>),
    /// It failed (why); the dispatcher retries it or gives up on it.
    Failed(String),
    /// It never started: the run was interrupted first.
    Cancelled,
}

/// What an executor tells the dispatcher.
#[derive(Debug)]
pub(crate) enum JobReport {
    /// The job started on `worker` (a slot number) on `host` (where known).
    Started {
        task: usize,
        attempt: u32,
        worker: usize,
        host: Option<String>,
    },
    Ended {
        task: usize,
        attempt: u32,
        worker: usize,
        host: Option<String>,
        /// Wall seconds from start to end, as the executor saw them.
        wall_seconds: f64,
        end: JobEnd,
    },
}

pub(crate) trait Executor {
    /// Shown in progress and records: `local`, `process`, `slurm`.
    fn name(&self) -> &'static str;
    /// Jobs it takes at once; the dispatcher never hands it more.
    fn capacity(&self) -> usize;
    /// Progress lines worth showing (one per worker, at most a few).
    fn display_slots(&self) -> usize {
        self.capacity().min(8)
    }
    fn submit(&mut self, job: Job);
    /// Called after a round of submissions: an executor that batches (Slurm) sends them.
    fn flush(&mut self) {}
    /// The next report, waiting at most `timeout`.
    fn poll(&mut self, timeout: Duration) -> Option<JobReport>;
    /// Stops one job (it ran past its time limit), if the executor can; its end is still
    /// reported, and the dispatcher ignores it.
    fn kill(&mut self, task: usize, attempt: u32);
    /// Ctrl-C: no job that has not started may start. Executors that can stop running
    /// jobs (processes, Slurm jobs) stop them; the cache stays valid either way, as
    /// entries are renamed into place whole.
    fn cancel_all(&mut self);
}

/// Worker threads in this process: the fastest executor, and the one every other
/// executor's task (`facade task run`) uses inside itself. A panic in a task is caught;
/// an abort or a segfault takes the run down (use `process` where that matters).
///
/// The threads are not joined: one stuck in a task that never returns (past its time
/// limit) is left behind when the run ends, rather than hanging it.
pub(crate) struct Local {
    jobs: Option<channel::Sender<Job>>,
    reports: channel::Receiver<JobReport>,
    workers: usize,
}

impl Local {
    /// Starts `workers` threads, each running tasks with `threads` threads.
    pub(crate) fn start(
        cache: &Cache,
        scenes: &Arc<Scenes>,
        workers: usize,
        threads: usize,
    ) -> Local {
        let (job_tx, job_rx) = channel::unbounded::<Job>();
        let (rep_tx, rep_rx) = channel::unbounded::<JobReport>();
        for w in 0..workers {
            let (job_rx, rep_tx) = (job_rx.clone(), rep_tx.clone());
            let (cache, scenes) = (cache.clone(), scenes.clone());
            std::thread::spawn(move || {
                for job in job_rx {
                    let (task, attempt) = (job.task, job.attempt);
                    if runner::interrupted() {
                        let _ = rep_tx.send(JobReport::Ended {
                            task,
                            attempt,
                            worker: w,
                            host: None,
                            wall_seconds: 0.0,
                            end: JobEnd::Cancelled,
                        });
                        continue;
                    }
                    let _ = rep_tx.send(JobReport::Started {
                        task,
                        attempt,
                        worker: w,
                        host: None,
                    });
                    let wall = Instant::now();
                    let result = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
                        runner::run_one(
                            &scenes,
                            &cache,
                            &job.spec,
                            job.upstream,
                            job.transitive,
                            threads,
                            Commit::New,
                        )
                    }))
                    .unwrap_or_else(|p| {
                        Err(TaskError::Panicked(
                            p.downcast_ref::<String>()
                                .cloned()
                                .or_else(|| p.downcast_ref::<&str>().map(|s| s.to_string()))
                                .unwrap_or_default(),
                        ))
                    });
                    let end = match result {
                        Ok(m) => JobEnd::Done(Box::new(m)),
                        Err(e) => JobEnd::Failed(e.to_string()),
                    };
                    let sent = rep_tx.send(JobReport::Ended {
                        task,
                        attempt,
                        worker: w,
                        host: None,
                        wall_seconds: wall.elapsed().as_secs_f64(),
                        end,
                    });
                    if sent.is_err() {
                        break;
                    }
                }
            });
        }
        Local {
            jobs: Some(job_tx),
            reports: rep_rx,
            workers,
        }
    }
}

impl Drop for Local {
    fn drop(&mut self) {
        // Closing the queue ends the workers once they finish what they hold.
        self.jobs.take();
    }
}

impl Executor for Local {
    fn name(&self) -> &'static str {
        "local"
    }

    fn capacity(&self) -> usize {
        self.workers
    }

    fn submit(&mut self, job: Job) {
        if let Some(tx) = &self.jobs {
            let _ = tx.send(job);
        }
    }

    fn poll(&mut self, timeout: Duration) -> Option<JobReport> {
        self.reports.recv_timeout(timeout).ok()
    }

    fn kill(&mut self, _task: usize, _attempt: u32) {
        // A thread can't be stopped from outside: it runs on, and its late end (its entry
        // is still valid and kept) is ignored.
    }

    fn cancel_all(&mut self) {
        // Workers check the interrupt flag before each job; running ones finish.
    }
}
