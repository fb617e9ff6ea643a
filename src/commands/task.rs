//! `facade task run KEY... --cache DIR`: tasks alone, each from its spec, the upstream
//! entries and the stored scenes in the cache (how a farm node runs them), through the
//! scheduler's own code. Nothing else is read: not the sequence, not the set's files.

use super::{Error, Result};
use crate::cache::{Cache, TaskState, TaskStatus};
use crate::exec::runner::{self, Commit, Status, TaskRecord, TaskSpec};
use crate::exec::tasks::Scenes;
use crate::hash::TaskKey;
use std::path::Path;

/// Runs one task of the cache into it, with `scenes` (shared between the keys of one
/// command); `commit` says how its entry goes in.
pub(crate) fn run_stored(
    cache: &Cache,
    scenes: &Scenes,
    key: TaskKey,
    threads: usize,
    commit: Commit,
) -> Result<TaskRecord> {
    let spec: TaskSpec = cache.read_spec(&key)?;
    let (upstream, transitive) = runner::inputs_from_cache(cache, &spec)
        .map_err(|source| Error::Upstream { key, source })?;
    let m = runner::run_one(scenes, cache, &spec, upstream, transitive, threads, commit)?;
    Ok(TaskRecord {
        key,
        id: spec.id,
        kind: spec.key_input.kind,
        status: Status::Run,
        early_cutoff: false,
        attempts: 1,
        wall_seconds: m.wall_seconds,
        cpu_seconds: m.cpu_seconds,
        error: None,
        log: Some(cache.manifest_path(&key)),
        host: Some(host()),
    })
}

/// Where this runs: the Slurm node's name inside a Slurm job, else the host's.
fn host() -> String {
    std::env::var("SLURMD_NODENAME")
        .ok()
        .filter(|s| !s.is_empty())
        .unwrap_or_else(crate::cache::host_name)
}

/// `facade task run KEY... --cache DIR`: runs each key in turn (a failed one does not
/// stop the others) and records each one's status in the cache for the executor that
/// started it. Returns each key's record or error, in order.
pub(crate) fn task_run(
    keys: &[TaskKey],
    cache_dir: &Path,
    threads: usize,
) -> Result<Vec<(TaskKey, Result<TaskRecord>)>> {
    let cache = Cache::open(cache_dir)?;
    let scenes = Scenes::default();
    let status = |state, error: Option<String>| TaskStatus {
        state,
        host: host(),
        job: std::env::var("SLURM_JOB_ID").ok(),
        pid: std::process::id(),
        error,
    };
    let mut out = Vec::new();
    for &key in keys {
        let _ = cache.write_status(&key, &status(TaskState::Running, None));
        let r = run_stored(&cache, &scenes, key, threads, Commit::New);
        let _ = match &r {
            Ok(_) => cache.write_status(&key, &status(TaskState::Done, None)),
            Err(e) => cache.write_status(&key, &status(TaskState::Failed, Some(e.to_string()))),
        };
        out.push((key, r));
    }
    Ok(out)
}
