//! The `process` executor: each task a `facade task run KEY --cache DIR` child process,
//! so an abort, a segfault or an out-of-memory kill in one task fails that task alone.
//! A child reads everything from the cache (its spec, upstream entries, stored scenes),
//! exactly as a farm node does; its entry in the cache says whether it succeeded, its
//! status file (or its exit) why not.

use super::executor::{Executor, Job, JobEnd, JobReport};
use crate::cache::{Cache, Verification};
use crossbeam::channel;
use std::collections::HashMap;
use std::io::Read;
use std::os::unix::process::{CommandExt, ExitStatusExt};
use std::path::PathBuf;
use std::process::{Command, Stdio};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

pub(crate) struct Process {
    exe: PathBuf,
    cache: Cache,
    slots: usize,
    threads: usize,
    /// Which slots are free.
    free: Vec<usize>,
    /// Running children by (task, attempt): process id (= its process group).
    running: Arc<Mutex<HashMap<(usize, u32), i32>>>,
    tx: channel::Sender<JobReport>,
    rx: channel::Receiver<JobReport>,
}

impl Process {
    /// `slots` children at once, each rendering with `threads` threads; `exe` is the
    /// facade binary the children run.
    pub(crate) fn new(exe: PathBuf, cache: &Cache, slots: usize, threads: usize) -> Process {
        let (tx, rx) = channel::unbounded();
        Process {
            exe,
            cache: cache.absolute(),
            slots: slots.max(1),
            threads,
            free: (0..slots.max(1)).rev().collect(),
            running: Arc::default(),
            tx,
            rx,
        }
    }
}

/// Why a child that did not leave an entry failed: its status file's error if it wrote
/// one, else how it exited, with the end of what it printed.
pub(super) fn why_failed(
    cache: &Cache,
    key: &crate::hash::TaskKey,
    exit: &str,
    stderr: &str,
) -> String {
    if let Some(e) = cache.read_status(key).and_then(|s| s.error) {
        return e;
    }
    let tail: String = stderr
        .lines()
        .rev()
        .take(3)
        .collect::<Vec<_>>()
        .into_iter()
        .rev()
        .collect::<Vec<_>>()
        .join(" | ");
    if tail.is_empty() {
        exit.to_string()
    } else {
        format!("{exit}: {tail}")
    }
}

impl Executor for Process {
    fn name(&self) -> &'static str {
        "process"
    }

    fn capacity(&self) -> usize {
        self.slots
    }

    fn submit(&mut self, job: Job) {
        let (task, attempt, key) = (job.task, job.attempt, job.spec.key);
        let worker = self.free.pop().unwrap_or(0);
        let mut cmd = Command::new(&self.exe);
        cmd.arg("task")
            .arg("run")
            .arg(key.hex())
            .arg("--cache")
            .arg(self.cache.root())
            .arg("--threads")
            .arg(self.threads.to_string())
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            // Its own process group: the terminal's Ctrl-C reaches the dispatcher only,
            // which decides; a kill reaches the child's threads and children too.
            .process_group(0);
        let parent = std::process::id() as libc::pid_t;
        // SAFETY: between fork and exec only async-signal-safe calls (prctl, getppid).
        // A driver killed with -9 can't stop its children; the kernel does, when the
        // thread that spawned them (the dispatcher's, which lives for the run) dies: a
        // task left running would hold a worker's share of the machine for nothing (its
        // entry would be written whole, or not at all).
        unsafe {
            cmd.pre_exec(move || {
                if libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGKILL) != 0 {
                    return Err(std::io::Error::last_os_error());
                }
                // The driver died before the prctl: no signal will come.
                if libc::getppid() != parent {
                    libc::_exit(1);
                }
                Ok(())
            });
        }
        let started = Instant::now();
        let mut child = match cmd.spawn() {
            Ok(c) => c,
            Err(e) => {
                self.free.push(worker);
                let _ = self.tx.send(JobReport::Ended {
                    task,
                    attempt,
                    worker,
                    host: None,
                    wall_seconds: 0.0,
                    end: JobEnd::Failed(format!("cannot start {}: {e}", self.exe.display())),
                });
                return;
            }
        };
        self.running
            .lock()
            .unwrap()
            .insert((task, attempt), child.id() as i32);
        let _ = self.tx.send(JobReport::Started {
            task,
            attempt,
            worker,
            host: None,
        });
        let (tx, cache, running) = (self.tx.clone(), self.cache.clone(), self.running.clone());
        std::thread::spawn(move || {
            let mut stderr = String::new();
            if let Some(mut e) = child.stderr.take() {
                let _ = e.read_to_string(&mut stderr);
            }
            let status = child.wait();
            running.lock().unwrap().remove(&(task, attempt));
            let exit = match &status {
                Ok(s) if s.success() => None,
                Ok(s) => Some(match (s.code(), s.signal()) {
                    (Some(c), _) => format!("`facade task run` exited with code {c}"),
                    (_, Some(sig)) => format!("`facade task run` was killed by signal {sig}"),
                    _ => "`facade task run` failed".to_string(),
                }),
                Err(e) => Some(format!("cannot wait for `facade task run`: {e}")),
            };
            // The entry is the truth: a child killed after its commit still succeeded.
            let end = match cache.verify(&key) {
                Verification::Verified(m) => JobEnd::Done(Box::new(m)),
                _ => JobEnd::Failed(why_failed(
                    &cache,
                    &key,
                    exit.as_deref().unwrap_or("`facade task run` left no entry"),
                    &stderr,
                )),
            };
            let _ = tx.send(JobReport::Ended {
                task,
                attempt,
                worker,
                host: None,
                wall_seconds: started.elapsed().as_secs_f64(),
                end,
            });
        });
    }

    fn poll(&mut self, timeout: Duration) -> Option<JobReport> {
        let r = self.rx.recv_timeout(timeout).ok();
        if let Some(JobReport::Ended { worker, .. }) = &r {
            self.free.push(*worker);
        }
        r
    }

    fn kill(&mut self, task: usize, attempt: u32) {
        if let Some(&pid) = self.running.lock().unwrap().get(&(task, attempt)) {
            // SAFETY: signalling a process group this executor started.
            unsafe { libc::kill(-pid, libc::SIGKILL) };
        }
    }

    fn cancel_all(&mut self) {
        for &pid in self.running.lock().unwrap().values() {
            // SAFETY: as in kill. SIGTERM: the task dies; its half-built entry is only in
            // the cache's tmp/, which the next run sweeps.
            unsafe { libc::kill(-pid, libc::SIGTERM) };
        }
    }
}
