//! `facade task run KEY --cache DIR`: one task alone, from its spec and the upstream
//! entries in the cache (how a farm node runs it), through the scheduler's own code.

use super::{Error, Result};
use crate::cache::Cache;
use crate::error::FileLoc;
use crate::exec::runner::{self, Commit, Status, TaskRecord, TaskSpec};
use crate::hash::TaskKey;
use crate::sequence::{self, Overrides, Sequence};
use std::path::Path;

/// A task as the cache describes it, with the sequence it was planned from, loaded as it
/// was then (same quality) and checked to read the same set.
pub(crate) struct Stored {
    pub spec: TaskSpec,
    pub seq: Sequence,
}

pub(crate) fn stored(cache: &Cache, key: &TaskKey) -> Result<Stored> {
    let spec: TaskSpec = cache.read_spec(key)?;
    let seq = sequence::load_file(
        &spec.sequence,
        &Overrides {
            quality: Some(spec.quality.clone()),
            ..Default::default()
        },
    )?;
    if let Some(h) = spec.key_input.inputs.get(&crate::plan::InputRole::Set)
        && *h != seq.set_hash
    {
        return Err(Error::SetChanged {
            set: FileLoc::file_only(&seq.set_path),
            task: spec.id,
        });
    }
    Ok(Stored { spec, seq })
}

/// `facade task run KEY --cache DIR`.
pub(crate) fn task_run(key: TaskKey, cache_dir: &Path, threads: usize) -> Result<TaskRecord> {
    let cache = Cache::open(cache_dir)?;
    let Stored { spec, seq } = stored(&cache, &key)?;
    let (upstream, transitive) = runner::inputs_from_cache(&cache, &spec)
        .map_err(|source| Error::Upstream { key, source })?;
    let m = runner::run_one(
        &seq,
        &cache,
        &spec,
        upstream,
        transitive,
        threads,
        Commit::New,
    )?;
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
    })
}
