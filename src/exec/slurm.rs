//! The `slurm` executor: the driver keeps the DAG and the cache (the model Nextflow
//! uses) and submits each task as it becomes ready, so early cutoff still saves work.
//! A job runs `facade task run KEY... --cache DIR` on a node that sees the cache.
//!
//! - Submission: `sbatch --parsable` of a script in `CACHE/slurm/<run id>/`, a job name
//!   `facade-<run id>-<kind>-<key>` (nothing from the YAML: names never reach a shell or
//!   Slurm), partition, account, time limit and extra options from the config.
//! - Truth: the task's entry in the cache says it succeeded; its status file
//!   (`status/<key>.json`) says why it failed. `squeue --me -t all` only says whether the
//!   job is alive (no accounting needed): a job that ends or leaves the queue without an
//!   entry failed, and the dispatcher retries it.
//! - Small tasks go several to a job (`tasks_per_job`), where Slurm's per-job overhead
//!   would dominate (docs/farm.md measures it).

use super::executor::{Executor, Job, JobEnd, JobReport};
use super::process::why_failed;
use crate::cache::{Cache, Verification};
use crate::hash::TaskKey;
use crate::plan::TaskKind;
use crate::settings::SlurmConfig;
use std::collections::{HashMap, VecDeque};
use std::path::PathBuf;
use std::process::Command;
use std::time::{Duration, Instant};

/// A job in the queue and the attempts it runs.
struct QueuedJob {
    tasks: Vec<(usize, u32, TaskKey)>,
    started: bool,
    host: Option<String>,
    submitted: Instant,
    /// The first time `squeue` did not list it.
    missing_since: Option<Instant>,
}

pub(crate) struct Slurm {
    config: SlurmConfig,
    exe: PathBuf,
    cache: Cache,
    run_id: String,
    dir: PathBuf,
    /// Submitted since the last flush.
    batch: Vec<Job>,
    jobs: HashMap<String, QueuedJob>,
    reports: VecDeque<JobReport>,
    last_poll: Option<Instant>,
}

/// `s` as one word for /bin/sh, whatever it holds.
pub(crate) fn shell_quote(s: &str) -> String {
    format!("'{}'", s.replace('\'', "'\\''"))
}

/// A Slurm job state that will not change any more.
fn finished(state: &str) -> bool {
    !matches!(
        state,
        "PENDING"
            | "RUNNING"
            | "CONFIGURING"
            | "COMPLETING"
            | "REQUEUED"
            | "REQUEUE_FED"
            | "REQUEUE_HOLD"
            | "RESIZING"
            | "SUSPENDED"
            | "STOPPED"
            | "SIGNALING"
            | "STAGE_OUT"
            | "RESV_DEL_HOLD"
    )
}

/// Why running `sbatch`/`squeue` failed.
#[derive(Debug, thiserror::Error)]
pub enum SlurmError {
    #[error("cannot run `{command}` ({source}): is Slurm installed and on PATH?")]
    Spawn {
        command: &'static str,
        #[source]
        source: std::io::Error,
    },
    #[error("`{command}` failed: {stderr}")]
    Failed {
        command: &'static str,
        stderr: String,
    },
    #[error("cannot write the job script {}: {source}", path.display())]
    Script {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
}

fn run(command: &'static str, args: &[String]) -> Result<String, SlurmError> {
    let out = Command::new(command)
        .args(args)
        .output()
        .map_err(|source| SlurmError::Spawn { command, source })?;
    if !out.status.success() {
        return Err(SlurmError::Failed {
            command,
            stderr: String::from_utf8_lossy(&out.stderr).trim().to_string(),
        });
    }
    Ok(String::from_utf8_lossy(&out.stdout).into_owned())
}

impl Slurm {
    /// Checks that Slurm answers (`squeue`) before anything is submitted.
    pub(crate) fn new(
        config: SlurmConfig,
        exe: PathBuf,
        cache: &Cache,
        run_id: String,
    ) -> Result<Slurm, SlurmError> {
        run(
            "squeue",
            &["--me".into(), "-h".into(), "-o".into(), "%i".into()],
        )?;
        let cache = cache.absolute();
        let dir = cache.farm_dir("slurm", &run_id);
        std::fs::create_dir_all(&dir).map_err(|source| SlurmError::Script {
            path: dir.clone(),
            source,
        })?;
        Ok(Slurm {
            config,
            exe,
            cache,
            run_id,
            dir,
            batch: Vec::new(),
            jobs: HashMap::new(),
            reports: VecDeque::new(),
            last_poll: None,
        })
    }

    fn script(&self, keys: &[TaskKey]) -> String {
        let keys: Vec<String> = keys.iter().map(|k| k.hex()).collect();
        format!(
            "#!/bin/sh\n# facade run {run}: written by the driver; runs tasks from the cache.\nexec {exe} task run {keys} --cache {cache} --threads {threads}\n",
            run = self.run_id,
            exe = shell_quote(&self.exe.to_string_lossy()),
            keys = keys.join(" "),
            cache = shell_quote(&self.cache.root().to_string_lossy()),
            threads = self.config.cpus_per_task.max(1),
        )
    }

    fn sbatch(&self, kind: TaskKind, keys: &[TaskKey]) -> Result<String, SlurmError> {
        let path = self.dir.join(format!("{}.sh", keys[0].hex()));
        crate::atomic::write_bytes_atomically(&path, self.script(keys).as_bytes()).map_err(
            |source| SlurmError::Script {
                path: path.clone(),
                source,
            },
        )?;
        let mut args = vec![
            "--parsable".to_string(),
            format!(
                "--job-name=facade-{}-{}-{}",
                self.run_id,
                kind.name(),
                keys[0].short()
            ),
            format!("--output={}", self.dir.join("%j.log").display()),
            format!("--chdir={}", self.dir.display()),
            "--ntasks=1".into(),
            format!("--cpus-per-task={}", self.config.cpus_per_task.max(1)),
            // One job per attempt: the dispatcher resubmits what fails.
            "--no-requeue".into(),
        ];
        if let Some(p) = &self.config.partition {
            args.push(format!("--partition={p}"));
        }
        if let Some(a) = &self.config.account {
            args.push(format!("--account={a}"));
        }
        if let Some(t) = &self.config.time_limit {
            args.push(format!("--time={t}"));
        }
        args.extend(self.config.extra_args.iter().cloned());
        args.push(path.to_string_lossy().into_owned());
        let out = run("sbatch", &args)?;
        // `--parsable`: "jobid" or "jobid;cluster".
        Ok(out.trim().split(';').next().unwrap_or("").to_string())
    }

    /// Asks `squeue` about our jobs and turns what changed into reports.
    fn refresh(&mut self) {
        let Ok(out) = run(
            "squeue",
            &[
                "--me".into(),
                "-h".into(),
                "-t".into(),
                "all".into(),
                "-o".into(),
                "%i|%T|%N".into(),
            ],
        ) else {
            // The controller did not answer: nothing is known, try again later.
            return;
        };
        let states: HashMap<&str, (&str, &str)> = out
            .lines()
            .filter_map(|l| {
                let mut f = l.trim().splitn(3, '|');
                Some((f.next()?, (f.next()?, f.next().unwrap_or(""))))
            })
            .collect();
        let mut ended = Vec::new();
        for (id, job) in self.jobs.iter_mut() {
            let state = match states.get(id.as_str()) {
                Some(&(state, node)) => {
                    job.missing_since = None;
                    if !job.started && state != "PENDING" && !node.is_empty() {
                        job.started = true;
                        job.host = Some(node.to_string());
                        for &(task, attempt, _) in &job.tasks {
                            self.reports.push_back(JobReport::Started {
                                task,
                                attempt,
                                worker: 0,
                                host: job.host.clone(),
                            });
                        }
                    }
                    state.to_string()
                }
                None => {
                    // Purged from the queue (MinJobAge) or lost by the controller; give a
                    // just-submitted job a moment to show up.
                    let since = *job.missing_since.get_or_insert_with(Instant::now);
                    if since.elapsed() < Duration::from_secs(5) {
                        continue;
                    }
                    "GONE".to_string()
                }
            };
            if finished(&state) {
                ended.push((id.clone(), state));
            }
        }
        for (id, state) in ended {
            let job = self.jobs.remove(&id).expect("listed");
            for (task, attempt, key) in job.tasks {
                let end = match self.cache.verify(&key) {
                    Verification::Verified(m) => JobEnd::Done(Box::new(m)),
                    _ => {
                        let status = self.cache.read_status(&key);
                        let own = status
                            .as_ref()
                            .is_some_and(|s| s.job.as_deref() == Some(&id));
                        let exit = format!(
                            "Slurm job {id} ended {state} without an entry{}",
                            if own { "" } else { " (the task never started)" }
                        );
                        JobEnd::Failed(if own {
                            why_failed(&self.cache, &key, &exit, "")
                        } else {
                            exit
                        })
                    }
                };
                self.reports.push_back(JobReport::Ended {
                    task,
                    attempt,
                    worker: 0,
                    host: job.host.clone(),
                    wall_seconds: job.submitted.elapsed().as_secs_f64(),
                    end,
                });
            }
        }
    }
}

impl Executor for Slurm {
    fn name(&self) -> &'static str {
        "slurm"
    }

    fn capacity(&self) -> usize {
        self.config.max_jobs.max(1) * self.config.tasks_per_job.max(1)
    }

    fn display_slots(&self) -> usize {
        0
    }

    fn submit(&mut self, job: Job) {
        self.batch.push(job);
    }

    fn flush(&mut self) {
        let mut by_kind: Vec<(TaskKind, Vec<Job>)> = Vec::new();
        for job in self.batch.drain(..) {
            let kind = job.spec.key_input.kind;
            match by_kind.iter_mut().find(|(k, _)| *k == kind) {
                Some((_, v)) => v.push(job),
                None => by_kind.push((kind, vec![job])),
            }
        }
        let per_job = self.config.tasks_per_job.max(1);
        for (kind, jobs) in by_kind {
            for group in jobs.chunks(per_job) {
                let keys: Vec<TaskKey> = group.iter().map(|j| j.spec.key).collect();
                match self.sbatch(kind, &keys) {
                    Ok(id) => {
                        self.jobs.insert(
                            id,
                            QueuedJob {
                                tasks: group
                                    .iter()
                                    .map(|j| (j.task, j.attempt, j.spec.key))
                                    .collect(),
                                started: false,
                                host: None,
                                submitted: Instant::now(),
                                missing_since: None,
                            },
                        );
                    }
                    Err(e) => {
                        for j in group {
                            self.reports.push_back(JobReport::Ended {
                                task: j.task,
                                attempt: j.attempt,
                                worker: 0,
                                host: None,
                                wall_seconds: 0.0,
                                end: JobEnd::Failed(e.to_string()),
                            });
                        }
                    }
                }
            }
        }
    }

    fn poll(&mut self, timeout: Duration) -> Option<JobReport> {
        if let Some(r) = self.reports.pop_front() {
            return Some(r);
        }
        let interval = Duration::from_secs_f64(self.config.poll_seconds.max(0.05));
        let due = self
            .last_poll
            .map_or(Duration::ZERO, |t| interval.saturating_sub(t.elapsed()));
        if due > timeout {
            std::thread::sleep(timeout);
            return None;
        }
        std::thread::sleep(due);
        self.last_poll = Some(Instant::now());
        self.refresh();
        self.reports.pop_front()
    }

    fn kill(&mut self, task: usize, attempt: u32) {
        let ids: Vec<String> = self
            .jobs
            .iter()
            .filter(|(_, j)| j.tasks.iter().any(|t| t.0 == task && t.1 == attempt))
            .map(|(id, _)| id.clone())
            .collect();
        if !ids.is_empty() {
            let _ = run("scancel", &ids);
        }
    }

    fn cancel_all(&mut self) {
        let ids: Vec<String> = self.jobs.keys().cloned().collect();
        if !ids.is_empty() {
            let _ = run("scancel", &ids);
        }
    }
}

/// The script file of a job, for tests and docs.
#[cfg(test)]
pub(crate) fn script_for(
    exe: &std::path::Path,
    cache: &std::path::Path,
    keys: &[TaskKey],
) -> String {
    let s = Slurm {
        config: SlurmConfig::default(),
        exe: exe.to_path_buf(),
        cache: Cache::open(cache).unwrap(),
        run_id: "test".into(),
        dir: cache.to_path_buf(),
        batch: Vec::new(),
        jobs: HashMap::new(),
        reports: VecDeque::new(),
        last_poll: None,
    };
    s.script(keys)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A job script passes the facade binary and the cache to the shell as one word
    /// each, whatever their paths hold, and nothing in them runs.
    #[test]
    fn a_job_script_quotes_every_path() {
        let root = std::env::temp_dir().join(format!("facade-slurm-quote-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&root);
        let weird = root.join("we'ird $(touch PWNED) `touch PWNED2`; dir");
        std::fs::create_dir_all(&weird).unwrap();
        let exe = weird.join("facade");
        let args_file = root.join("args");
        std::fs::write(
            &exe,
            format!(
                "#!/bin/sh\nfor a in \"$@\"; do printf '%s\\n' \"$a\"; done > {}\n",
                shell_quote(&args_file.to_string_lossy())
            ),
        )
        .unwrap();
        use std::os::unix::fs::PermissionsExt;
        std::fs::set_permissions(&exe, std::fs::Permissions::from_mode(0o755)).unwrap();
        let cache = weird.join("cache");
        let keys = [TaskKey([1; 32]), TaskKey([2; 32])];
        let script = root.join("job.sh");
        std::fs::write(&script, script_for(&exe, &cache, &keys)).unwrap();
        let st = std::process::Command::new("sh")
            .arg(&script)
            .current_dir(&root)
            .status()
            .unwrap();
        assert!(st.success());
        let args: Vec<String> = std::fs::read_to_string(&args_file)
            .unwrap()
            .lines()
            .map(String::from)
            .collect();
        assert_eq!(
            args,
            [
                "task".to_string(),
                "run".into(),
                keys[0].hex(),
                keys[1].hex(),
                "--cache".into(),
                cache.to_string_lossy().into_owned(),
                "--threads".into(),
                "1".into()
            ]
        );
        for p in ["PWNED", "PWNED2"] {
            assert!(!root.join(p).exists() && !weird.join(p).exists());
        }
        let _ = std::fs::remove_dir_all(&root);
    }

    #[test]
    fn only_final_slurm_states_end_a_job() {
        for s in [
            "PENDING",
            "RUNNING",
            "COMPLETING",
            "REQUEUED",
            "CONFIGURING",
        ] {
            assert!(!finished(s), "{s}");
        }
        for s in [
            "COMPLETED",
            "FAILED",
            "CANCELLED",
            "NODE_FAIL",
            "TIMEOUT",
            "OUT_OF_MEMORY",
        ] {
            assert!(finished(s), "{s}");
        }
    }
}
