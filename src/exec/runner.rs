//! What a run is made of, whichever executor runs it: the spec a task runs from alone
//! ([`TaskSpec`]), what happens in a run ([`Event`], [`TaskRecord`]), and [`run_one`],
//! the one code path that runs a task into the cache (worker threads, `facade task run`
//! on a farm node, `facade report`). The dispatcher is [`super::dispatch`].

use super::tasks::{self, Scenes, TaskError, TaskInput, Upstream};
use crate::cache::{Cache, EntryManifest, Verification};
use crate::hash::{ContentHash, TaskKey, hash_json};
use crate::plan::{KeyInput, Plan, TaskKind, TaskParams};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::PathBuf;
use std::time::Instant;

/// Where a plan came from: a sequence file and the quality it was planned with.
#[derive(Debug, Clone)]
pub(crate) struct Origin {
    pub sequence: PathBuf,
    pub quality: String,
}

impl Origin {
    pub(crate) fn of(seq: &crate::sequence::Sequence) -> Origin {
        Origin {
            sequence: std::fs::canonicalize(&seq.path).unwrap_or_else(|_| seq.path.clone()),
            quality: seq.quality.clone(),
        }
    }
}

/// Everything `facade task run KEY` needs to run a task alone (written to the cache as
/// the plan is run): with the upstream entries and the stored scenes its key input
/// names, a farm node needs only the cache.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub(crate) struct TaskSpec {
    pub key: TaskKey,
    pub id: String,
    pub key_input: KeyInput,
    /// The sequence file (absolute) and the quality it was planned with: for people and
    /// `facade plan`'s explanations; running the task reads neither.
    pub sequence: PathBuf,
    pub quality: String,
    /// Upstream tasks: key and parameters.
    pub upstream: Vec<UpstreamSpec>,
    /// Every task upstream, directly or not.
    pub transitive: Vec<TaskKey>,
}

/// An upstream task in a [`TaskSpec`]: its key and its (typed) parameters.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(try_from = "RawUpstreamSpec")]
pub(crate) struct UpstreamSpec {
    pub kind: TaskKind,
    pub key: TaskKey,
    pub params: TaskParams,
}

#[derive(Deserialize)]
struct RawUpstreamSpec {
    kind: TaskKind,
    key: TaskKey,
    params: serde_json::Value,
}

impl TryFrom<RawUpstreamSpec> for UpstreamSpec {
    type Error = String;
    fn try_from(r: RawUpstreamSpec) -> Result<Self, String> {
        let params = TaskParams::read(r.kind, r.params)
            .map_err(|e| format!("the parameters of upstream {}: {e}", r.key.short()))?;
        Ok(UpstreamSpec {
            kind: r.kind,
            key: r.key,
            params,
        })
    }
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
    /// The machine (a Slurm node) it ran on, where the executor knows.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub host: Option<String>,
}

/// What happens in a run, in order: `RunStarted`, then per task `Cached`, `Skipped`, or
/// `Started` followed by `Finished`, `Retrying` or `Failed` (and `Corrupt` before a
/// corrupt entry is rebuilt), then `RunFinished`. Tasks are indices into the plan.
#[derive(Debug, Clone)]
pub enum Event {
    RunStarted {
        tasks: usize,
        /// Progress lines worth showing (one per worker, at most a few).
        workers: usize,
        /// The executor: `local`, `process`, `slurm`.
        backend: &'static str,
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
    scenes: &Scenes,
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
    // A slow task (PATTERN=SECONDS), for the farm tests that kill a node under it.
    if let Ok(v) = std::env::var("FACADE_INJECT_SLEEP")
        && let Some((pattern, secs)) = v.rsplit_once('=')
        && !pattern.is_empty()
        && spec.id.contains(pattern)
        && let Ok(secs) = secs.parse::<f64>()
    {
        std::thread::sleep(std::time::Duration::from_secs_f64(secs.clamp(0.0, 3600.0)));
    }
    // A crash (abort: no unwinding, no cleanup), for the executors' fault tests.
    if let Ok(pattern) = std::env::var("FACADE_INJECT_ABORT")
        && !pattern.is_empty()
        && spec.id.contains(&pattern)
    {
        eprintln!("FACADE_INJECT_ABORT: aborting in {}", spec.id);
        std::process::abort();
    }
    let refs: Vec<&EntryManifest> = upstream.iter().map(|u| &u.manifest).collect();
    let ck = content_key(&spec.key_input, &refs);
    let tmp = cache.begin(&spec.key)?;
    let out = tmp.join("out");
    let wall = Instant::now();
    let cpu = crate::cpu_time::thread_cpu_seconds();
    let input = TaskInput {
        scenes,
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
    for u in &spec.upstream {
        upstream.push(Upstream {
            kind: u.kind,
            manifest: verified(&u.key)?,
            params: u.params.clone(),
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

pub(crate) fn transitive(plan: &Plan, i: usize) -> Vec<usize> {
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

pub(crate) fn spec_of(origin: &Origin, plan: &Plan, i: usize) -> TaskSpec {
    let t = &plan.tasks[i];
    TaskSpec {
        key: t.key,
        id: t.id.clone(),
        key_input: t.key_input.clone(),
        sequence: origin.sequence.clone(),
        quality: origin.quality.clone(),
        upstream: t
            .upstream
            .iter()
            .map(|&u| UpstreamSpec {
                kind: plan.tasks[u].key_input.kind,
                key: plan.tasks[u].key,
                params: plan.tasks[u].key_input.params.clone(),
            })
            .collect(),
        transitive: transitive(plan, i)
            .into_iter()
            .map(|j| plan.tasks[j].key)
            .collect(),
    }
}
