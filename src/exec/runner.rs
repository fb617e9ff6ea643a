//! The local scheduler. One owner of run state (this dispatcher) hands ready tasks to N
//! worker threads and gets results back over channels; workers only do work. Every task
//! is looked up in the cache by key first, then by content (early cutoff), and only then
//! run; a failing task is retried, then its dependents are skipped while everything else
//! still runs. The dispatcher prints nothing: it tells the [`Reporter`] its caller hands
//! in what happens ([`Event`]), from `RunStarted` to `RunFinished`.

use super::tasks::{self, TaskError, TaskInput, Upstream};
use crate::cache::{Cache, EntryManifest, Verification};
use crate::hash::{ContentHash, TaskKey, hash_json};
use crate::plan::{KeyInput, Plan, TaskKind};
use crate::sequence::Sequence;
use crossbeam::channel;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::PathBuf;
use std::time::Instant;

/// Everything `facade task run KEY` needs to run a task alone (written to the cache as
/// the plan is run; a farm node needs only this and the cache).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub(crate) struct TaskSpec {
    pub key: TaskKey,
    pub id: String,
    pub key_input: KeyInput,
    /// The sequence file (absolute) and the quality it was planned with.
    pub sequence: PathBuf,
    pub quality: String,
    /// Upstream tasks: kind, key, parameters.
    pub upstream: Vec<(TaskKind, TaskKey, serde_json::Value)>,
    /// Every task upstream, directly or not.
    pub transitive: Vec<TaskKey>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Status {
    Cached,
    Run,
    Failed,
    Skipped,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct TaskRecord {
    pub key: TaskKey,
    pub id: String,
    pub kind: TaskKind,
    pub status: Status,
    /// Reused through early cutoff (same inputs as another entry).
    pub early_cutoff: bool,
    pub attempts: u32,
    pub wall_seconds: f64,
    pub cpu_seconds: f64,
    pub error: Option<String>,
    /// Where the task's log is (its entry's manifest), if it has one.
    pub log: Option<PathBuf>,
}

/// What happens in a run, in order: `RunStarted`, then per task `Cached`, `Skipped`, or
/// `Started` followed by `Finished`, `Retrying` or `Failed` (and `Corrupt` before a
/// corrupt entry is rebuilt), then `RunFinished`. Tasks are indices into the plan.
#[derive(Debug, Clone)]
pub enum Event {
    RunStarted {
        tasks: usize,
        workers: usize,
    },
    Started {
        task: usize,
        worker: usize,
        attempt: u32,
    },
    Finished {
        task: usize,
        worker: usize,
        record: TaskRecord,
    },
    Cached {
        task: usize,
        record: TaskRecord,
    },
    Corrupt {
        task: usize,
        why: String,
    },
    /// A worker's attempt failed; the task is queued again.
    Retrying {
        task: usize,
        worker: usize,
        error: String,
    },
    /// The task failed for good: on a worker, or before it reached one (`None`).
    Failed {
        task: usize,
        worker: Option<usize>,
        record: TaskRecord,
    },
    Skipped {
        task: usize,
        because: String,
    },
    RunFinished {
        wall_seconds: f64,
        /// Stopped by Ctrl-C: what had not started is skipped.
        interrupted: bool,
    },
}

/// Where a run's events go: a progress display, a log, a test's counter.
pub trait Reporter {
    fn event(&mut self, plan: &Plan, event: &Event);
}

/// A reporter that shows nothing.
pub struct Silent;

impl Reporter for Silent {
    fn event(&mut self, _: &Plan, _: &Event) {}
}

/// How a finished task's entry goes into the cache.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Commit {
    /// A new entry; if one appeared meanwhile (an earlier attempt, a farm node), it stays.
    New,
    /// The new entry replaces the one there, in one step (`facade report` rebuilding).
    Replace,
}

/// An upstream entry a task run alone needs is not usable.
#[derive(Debug, thiserror::Error)]
pub enum UpstreamError {
    #[error("upstream task {} is not in the cache yet: run it first", .0.short())]
    Missing(TaskKey),
    #[error("the cache entry of upstream task {key} is corrupt ({1}): run its sequence again", key = .0.short())]
    Corrupt(TaskKey, String),
    #[error("the cache entry of upstream task {key} cannot be read: {1}", key = .0.short())]
    Unreadable(TaskKey, #[source] crate::error::IoError),
}

pub(crate) struct RunOptions {
    pub workers: usize,
    pub retries: u32,
    /// Threads inside each task (render pools): workers x threads stays near the cores.
    pub threads_per_task: usize,
}

pub struct RunSummary {
    pub records: Vec<TaskRecord>,
    pub wall_seconds: f64,
    /// Stopped by Ctrl-C.
    pub interrupted: bool,
}

static INTERRUPTED: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

extern "C" fn on_sigint(_: libc::c_int) {
    INTERRUPTED.store(true, std::sync::atomic::Ordering::SeqCst);
    // A second Ctrl-C kills at once (the cache stays consistent either way).
    // SAFETY: signal() is async-signal-safe.
    unsafe { libc::signal(libc::SIGINT, libc::SIG_DFL) };
}

/// Ctrl-C stops a run cleanly: no new task starts, the running ones finish and are
/// stored, the rest are recorded as skipped.
pub(crate) fn stop_on_ctrl_c() {
    INTERRUPTED.store(false, std::sync::atomic::Ordering::SeqCst);
    // SAFETY: installing a handler that only stores to an atomic.
    unsafe { libc::signal(libc::SIGINT, on_sigint as *const () as libc::sighandler_t) };
}

pub(crate) fn interrupted() -> bool {
    INTERRUPTED.load(std::sync::atomic::Ordering::SeqCst)
}

/// The key early cutoff matches on: what the task reads, with upstream *outputs* in place
/// of upstream keys, so a task whose upstream reran to identical bytes is not rerun.
pub(crate) fn content_key(input: &KeyInput, upstream: &[&EntryManifest]) -> ContentHash {
    let mut outs: Vec<ContentHash> = upstream.iter().map(|m| m.outputs_digest()).collect();
    outs.sort();
    ContentHash(hash_json(&(
        input.kind,
        input.version,
        &input.params,
        &input.inputs,
        outs,
    )))
}

/// Runs one task into the cache: the code path of both the scheduler and `task run`.
pub(crate) fn run_one(
    seq: &Sequence,
    cache: &Cache,
    spec: &TaskSpec,
    upstream: Vec<Upstream>,
    transitive: Vec<EntryManifest>,
    threads: usize,
    commit: Commit,
) -> Result<EntryManifest, TaskError> {
    // Fault injection for tests and drills: a task whose id contains this text fails.
    if let Ok(pattern) = std::env::var("FACADE_INJECT_FAILURE")
        && !pattern.is_empty()
        && spec.id.contains(&pattern)
    {
        return Err(TaskError::Injected(pattern));
    }
    let refs: Vec<&EntryManifest> = upstream.iter().map(|u| &u.manifest).collect();
    let ck = content_key(&spec.key_input, &refs);
    let tmp = cache.begin(&spec.key)?;
    let out = tmp.join("out");
    let wall = Instant::now();
    let cpu = crate::cpu_time::thread_cpu_seconds();
    let input = TaskInput {
        seq,
        kind: spec.key_input.kind,
        params: &spec.key_input.params,
        inputs: &spec.key_input.inputs,
        upstream,
        transitive,
        cache,
        out: &out,
        threads,
    };
    let outcome = match tasks::execute(&input) {
        Ok(o) => o,
        Err(e) => {
            let _ = std::fs::remove_dir_all(&tmp);
            return Err(e);
        }
    };
    let manifest = EntryManifest {
        key: spec.key,
        id: spec.id.clone(),
        kind: spec.key_input.kind,
        outputs: BTreeMap::new(),
        wall_seconds: wall.elapsed().as_secs_f64(),
        cpu_seconds: crate::cpu_time::thread_cpu_seconds() - cpu + outcome.pool_cpu_seconds,
        rays: outcome.rays,
        memory_bytes: outcome.memory_bytes,
        log: outcome.log,
        render_cost: outcome.render_cost,
        content_key: ck,
    };
    match commit {
        Commit::New => cache.commit(&tmp, manifest),
        Commit::Replace => cache.commit_replacing(&tmp, manifest),
    }
    .inspect_err(|_| {
        let _ = std::fs::remove_dir_all(&tmp);
    })
    .map_err(TaskError::from)
}

/// A task's upstream entries as a task run alone finds them in the cache: the direct
/// ones (with their kinds and parameters) and every transitive one, each verified.
pub(crate) fn inputs_from_cache(
    cache: &Cache,
    spec: &TaskSpec,
) -> std::result::Result<(Vec<Upstream>, Vec<EntryManifest>), UpstreamError> {
    let verified = |key: &TaskKey| match cache.verify(key) {
        Verification::Verified(m) => Ok(m),
        Verification::Missing => Err(UpstreamError::Missing(*key)),
        Verification::Corrupt(why) => Err(UpstreamError::Corrupt(*key, why)),
        Verification::Unreadable(e) => Err(UpstreamError::Unreadable(*key, e)),
    };
    let mut upstream = Vec::new();
    for (kind, k, params) in &spec.upstream {
        upstream.push(Upstream {
            kind: *kind,
            manifest: verified(k)?,
            params: params.clone(),
        });
    }
    let mut transitive = Vec::new();
    for k in &spec.transitive {
        transitive.push(match upstream.iter().find(|u| u.manifest.key == *k) {
            Some(u) => u.manifest.clone(),
            None => verified(k)?,
        });
    }
    Ok((upstream, transitive))
}

fn transitive(plan: &Plan, i: usize) -> Vec<usize> {
    let mut seen = vec![false; plan.tasks.len()];
    let mut stack: Vec<usize> = plan.tasks[i].upstream.clone();
    let mut out = Vec::new();
    while let Some(j) = stack.pop() {
        if !seen[j] {
            seen[j] = true;
            out.push(j);
            stack.extend(plan.tasks[j].upstream.iter().copied());
        }
    }
    out.sort();
    out
}

pub(crate) fn spec_of(seq: &Sequence, plan: &Plan, i: usize) -> TaskSpec {
    let t = &plan.tasks[i];
    TaskSpec {
        key: t.key,
        id: t.id.clone(),
        key_input: t.key_input.clone(),
        sequence: std::fs::canonicalize(&seq.path).unwrap_or_else(|_| seq.path.clone()),
        quality: seq.quality.clone(),
        upstream: t
            .upstream
            .iter()
            .map(|&u| {
                (
                    plan.tasks[u].key_input.kind,
                    plan.tasks[u].key,
                    plan.tasks[u].key_input.params.clone(),
                )
            })
            .collect(),
        transitive: transitive(plan, i)
            .into_iter()
            .map(|j| plan.tasks[j].key)
            .collect(),
    }
}

enum State {
    Waiting,
    Queued,
    Done(Box<EntryManifest>),
    Failed,
    Skipped,
}

/// What a worker needs of task `i`'s finished upstream: its direct upstream entries and
/// every transitive one (for costs).
fn job_inputs(plan: &Plan, state: &[State], i: usize) -> (Vec<Upstream>, Vec<EntryManifest>) {
    let done = |j: usize| match &state[j] {
        State::Done(m) => Some((**m).clone()),
        _ => None,
    };
    let upstream = plan.tasks[i]
        .upstream
        .iter()
        .map(|&u| Upstream {
            kind: plan.tasks[u].key_input.kind,
            manifest: done(u).expect("upstream is done"),
            params: plan.tasks[u].key_input.params.clone(),
        })
        .collect();
    (
        upstream,
        transitive(plan, i).into_iter().filter_map(done).collect(),
    )
}

struct Job {
    task: usize,
    attempt: u32,
    spec: TaskSpec,
    upstream: Vec<Upstream>,
    transitive: Vec<EntryManifest>,
}

struct JobResult {
    task: usize,
    worker: usize,
    attempt: u32,
    wall: f64,
    /// None: the worker has just started the task.
    result: Option<Result<EntryManifest, TaskError>>,
}

pub(crate) fn run_plan(
    seq: &Sequence,
    plan: &Plan,
    cache: &Cache,
    opts: &RunOptions,
    reporter: &mut dyn Reporter,
) -> RunSummary {
    let start = Instant::now();
    let n = plan.tasks.len();
    let workers = opts.workers.max(1);
    reporter.event(plan, &Event::RunStarted { tasks: n, workers });
    let mut state: Vec<State> = (0..n).map(|_| State::Waiting).collect();
    let mut records: Vec<Option<TaskRecord>> = vec![None; n];
    // The ready queue: a task enters it when its last upstream task is settled (done,
    // failed or skipped), so each settling costs its dependents, not a scan of the plan.
    let mut downstream: Vec<Vec<usize>> = vec![Vec::new(); n];
    let mut unsettled: Vec<usize> = vec![0; n];
    for (i, t) in plan.tasks.iter().enumerate() {
        let mut ups = t.upstream.clone();
        ups.sort_unstable();
        ups.dedup();
        unsettled[i] = ups.len();
        for u in ups {
            downstream[u].push(i);
        }
    }
    let mut ready: std::collections::VecDeque<usize> =
        (0..n).filter(|&i| unsettled[i] == 0).collect();
    let record = |i: usize,
                  status: Status,
                  early: bool,
                  attempts: u32,
                  m: Option<&EntryManifest>,
                  error: Option<String>| TaskRecord {
        key: plan.tasks[i].key,
        id: plan.tasks[i].id.clone(),
        kind: plan.tasks[i].key_input.kind,
        status,
        early_cutoff: early,
        attempts,
        wall_seconds: m.map_or(0.0, |m| m.wall_seconds),
        cpu_seconds: m.map_or(0.0, |m| m.cpu_seconds),
        error,
        log: m.map(|m| cache.manifest_path(&m.key)),
    };

    let (job_tx, job_rx) = channel::unbounded::<Job>();
    let (res_tx, res_rx) = channel::unbounded::<JobResult>();
    std::thread::scope(|scope| {
        for w in 0..workers {
            let (job_rx, res_tx) = (job_rx.clone(), res_tx.clone());
            let threads = opts.threads_per_task;
            scope.spawn(move || {
                for job in job_rx {
                    if interrupted() {
                        // Queued before Ctrl-C: give it back unstarted.
                        let _ = res_tx.send(JobResult {
                            task: job.task,
                            worker: w,
                            attempt: 0,
                            wall: 0.0,
                            result: Some(Err(TaskError::Interrupted)),
                        });
                        continue;
                    }
                    let _ = res_tx.send(JobResult {
                        task: job.task,
                        worker: w,
                        attempt: job.attempt,
                        wall: 0.0,
                        result: None,
                    });
                    let wall = Instant::now();
                    let result = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
                        run_one(
                            seq,
                            cache,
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
                    if res_tx
                        .send(JobResult {
                            task: job.task,
                            worker: w,
                            attempt: job.attempt,
                            wall: wall.elapsed().as_secs_f64(),
                            result: Some(result),
                        })
                        .is_err()
                    {
                        break;
                    }
                }
            });
        }
        drop(job_rx);
        drop(res_tx);

        // Marks task $i skipped, records why and tells the reporter.
        // Task $i has reached a final state: its dependents may now be ready.
        macro_rules! settled {
            ($i:expr) => {{
                for &d in &downstream[$i] {
                    unsettled[d] -= 1;
                    if unsettled[d] == 0 {
                        ready.push_back(d);
                    }
                }
            }};
        }
        macro_rules! skip {
            ($i:expr, $why:expr) => {{
                let why: String = $why;
                state[$i] = State::Skipped;
                settled!($i);
                records[$i] = Some(record(
                    $i,
                    Status::Skipped,
                    false,
                    0,
                    None,
                    Some(why.clone()),
                ));
                reporter.event(
                    plan,
                    &Event::Skipped {
                        task: $i,
                        because: why,
                    },
                );
            }};
        }
        // Task $i fails before it reaches a worker (its cache entry can't be used).
        macro_rules! fail_unrun {
            ($i:expr, $why:expr) => {{
                let r = record($i, Status::Failed, false, 0, None, Some($why));
                reporter.event(
                    plan,
                    &Event::Failed {
                        task: $i,
                        worker: None,
                        record: r.clone(),
                    },
                );
                records[$i] = Some(r);
                state[$i] = State::Failed;
                settled!($i);
            }};
        }
        let mut in_flight = 0usize;
        loop {
            // Settle everything that can be settled without running: cache hits, early
            // cutoffs, skips; queue the rest. Only ready tasks are looked at.
            while let Some(i) = ready.pop_front() {
                if interrupted() {
                    skip!(i, "interrupted (Ctrl-C)".to_string());
                    continue;
                }
                let ups = &plan.tasks[i].upstream;
                if let Some(&bad) = ups
                    .iter()
                    .find(|&&u| matches!(state[u], State::Failed | State::Skipped))
                {
                    skip!(
                        i,
                        format!("upstream {} did not complete", plan.tasks[bad].id)
                    );
                    continue;
                }
                let key = plan.tasks[i].key;
                // Reused as is, or (early cutoff) from an entry whose inputs had the
                // same content under another key. A corrupt entry is moved aside
                // first: the task is rebuilt in its place.
                let cached = match cache.verify(&key) {
                    Verification::Verified(m) => Some((m, false)),
                    Verification::Unreadable(e) => {
                        // Neither usable nor known to be corrupt: leave it alone.
                        fail_unrun!(i, format!("cannot read its cache entry: {e}"));
                        continue;
                    }
                    found => {
                        if let Verification::Corrupt(why) = found {
                            reporter.event(
                                plan,
                                &Event::Corrupt {
                                    task: i,
                                    why: why.clone(),
                                },
                            );
                            if let Err(e) = cache.quarantine(&key, &why) {
                                fail_unrun!(i, format!("cannot move its corrupt entry aside: {e}"));
                                continue;
                            }
                        }
                        let up_manifests: Vec<&EntryManifest> = ups
                            .iter()
                            .map(|&u| match &state[u] {
                                State::Done(m) => m.as_ref(),
                                _ => unreachable!(),
                            })
                            .collect();
                        let ck = content_key(&plan.tasks[i].key_input, &up_manifests);
                        cache
                            .by_content(&ck)
                            .and_then(|prev| cache.alias(&prev, &key, &plan.tasks[i].id).ok())
                            .map(|m| (m, true))
                    }
                };
                if let Some((m, early_cutoff)) = cached {
                    // A task run alone (`task run`, a farm node) needs its spec: one that is
                    // missing or garbled is written again.
                    if cache.read_spec::<TaskSpec>(&key).is_err() {
                        let _ = cache.write_spec(&key, &spec_of(seq, plan, i));
                    }
                    let r = record(i, Status::Cached, early_cutoff, 0, Some(&m), None);
                    reporter.event(
                        plan,
                        &Event::Cached {
                            task: i,
                            record: r.clone(),
                        },
                    );
                    records[i] = Some(r);
                    state[i] = State::Done(Box::new(m));
                    settled!(i);
                    continue;
                }
                let spec = spec_of(seq, plan, i);
                let _ = cache.write_spec(&key, &spec);
                let (upstream, trans) = job_inputs(plan, &state, i);
                state[i] = State::Queued;
                in_flight += 1;
                let _ = job_tx.send(Job {
                    task: i,
                    attempt: 1,
                    spec,
                    upstream,
                    transitive: trans,
                });
            }
            if in_flight == 0 {
                break;
            }
            let Ok(res) = res_rx.recv() else { break };
            let i = res.task;
            let Some(result) = res.result else {
                reporter.event(
                    plan,
                    &Event::Started {
                        task: i,
                        worker: res.worker,
                        attempt: res.attempt,
                    },
                );
                continue;
            };
            in_flight -= 1;
            if res.attempt == 0 {
                skip!(i, "interrupted (Ctrl-C)".to_string());
                continue;
            }
            match result {
                Ok(m) => {
                    let mut r = record(i, Status::Run, false, res.attempt, Some(&m), None);
                    r.wall_seconds = res.wall;
                    reporter.event(
                        plan,
                        &Event::Finished {
                            task: i,
                            worker: res.worker,
                            record: r.clone(),
                        },
                    );
                    records[i] = Some(r);
                    state[i] = State::Done(Box::new(m));
                    settled!(i);
                }
                Err(e) if res.attempt <= opts.retries => {
                    reporter.event(
                        plan,
                        &Event::Retrying {
                            task: i,
                            worker: res.worker,
                            error: e.to_string(),
                        },
                    );
                    let (upstream, trans) = job_inputs(plan, &state, i);
                    in_flight += 1;
                    let _ = job_tx.send(Job {
                        task: i,
                        attempt: res.attempt + 1,
                        spec: spec_of(seq, plan, i),
                        upstream,
                        transitive: trans,
                    });
                }
                Err(e) => {
                    let r = record(
                        i,
                        Status::Failed,
                        false,
                        res.attempt,
                        None,
                        Some(e.to_string()),
                    );
                    reporter.event(
                        plan,
                        &Event::Failed {
                            task: i,
                            worker: Some(res.worker),
                            record: r.clone(),
                        },
                    );
                    records[i] = Some(r);
                    state[i] = State::Failed;
                    settled!(i);
                }
            }
        }
        drop(job_tx);
    });
    let summary = RunSummary {
        records: records
            .into_iter()
            .enumerate()
            .map(|(i, r)| {
                r.unwrap_or_else(|| {
                    record(
                        i,
                        Status::Skipped,
                        false,
                        0,
                        None,
                        Some("not reached".into()),
                    )
                })
            })
            .collect(),
        wall_seconds: start.elapsed().as_secs_f64(),
        interrupted: interrupted(),
    };
    reporter.event(
        plan,
        &Event::RunFinished {
            wall_seconds: summary.wall_seconds,
            interrupted: summary.interrupted,
        },
    );
    summary
}
