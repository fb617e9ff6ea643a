//! `facade run`: runs a planned sequence on local workers and writes `OUTPUT/run.json`
//! ([`RunRecord`]) and `OUTPUT/report/`.

use super::{Error, Result};
use crate::cache::Cache;
use crate::error::{FileLoc, InputError, IoContext, IoOp};
use crate::exec::dispatch::{self, DispatchOptions};
use crate::exec::executor::{Executor, Local};
use crate::exec::process::Process;
use crate::exec::runner::{Origin, Reporter, RunSummary, Status, TaskRecord};
use crate::exec::slurm::Slurm;
use crate::exec::tasks::Scenes;
use crate::hash::TaskKey;
use crate::plan::{FacadeUse, Plan, TaskKind};
use crate::sequence::Sequence;
use crate::settings::Backend;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

pub(crate) fn cores() -> usize {
    std::thread::available_parallelism().map_or(1, |n| n.get())
}

/// `run.json`: what other tools read of a run (schema in docs/orchestrator.md).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub(crate) struct RunRecord {
    pub sequence: String,
    pub tasks: Counts,
    /// Per task kind, by name.
    pub by_kind: BTreeMap<String, Counts>,
    pub wall_seconds: f64,
    /// The cache the run used (absolute).
    pub cache: PathBuf,
    pub facades: Vec<FacadeUse>,
    pub records: Vec<TaskRecord>,
}

#[derive(Debug, Serialize, Deserialize, Default, Clone, Copy, PartialEq, Eq)]
pub(crate) struct Counts {
    pub planned: usize,
    pub run: usize,
    pub cached: usize,
    pub failed: usize,
    pub skipped: usize,
}

impl Counts {
    fn add(&mut self, s: Status) {
        self.planned += 1;
        match s {
            Status::Run => self.run += 1,
            Status::Cached => self.cached += 1,
            Status::Failed => self.failed += 1,
            Status::Skipped => self.skipped += 1,
        }
    }
}

impl RunRecord {
    pub(crate) fn new(seq: &Sequence, plan: &Plan, summary: &RunSummary) -> RunRecord {
        let mut tasks = Counts::default();
        let mut by_kind: BTreeMap<String, Counts> = TaskKind::ALL
            .iter()
            .map(|k| (k.name().to_string(), Counts::default()))
            .collect();
        for r in &summary.records {
            tasks.add(r.status);
            by_kind.get_mut(r.kind.name()).unwrap().add(r.status);
        }
        RunRecord {
            sequence: seq.name.clone(),
            tasks,
            by_kind,
            wall_seconds: summary.wall_seconds,
            cache: std::fs::canonicalize(&seq.cache).unwrap_or_else(|_| seq.cache.clone()),
            facades: plan.facades.clone(),
            records: summary.records.clone(),
        }
    }

    /// The `run.json` of a run's output folder.
    pub(crate) fn read(output: &Path) -> Result<RunRecord> {
        let path = output.join("run.json");
        read_json(&path, "is this a run's output folder?")
    }

    pub(crate) fn write(&self, output: &Path) -> Result<PathBuf> {
        let path = output.join("run.json");
        let json = serde_json::to_vec_pretty(self).expect("run records serialise");
        crate::atomic::write_bytes_atomically(&path, &json).io(IoOp::Write, &path)?;
        Ok(path)
    }

    /// The key of the run's report task.
    pub(crate) fn report_key(&self) -> Option<TaskKey> {
        self.records
            .iter()
            .find(|r| r.kind == TaskKind::Report)
            .map(|r| r.key)
    }
}

/// Reads a JSON file a user named (or one inside a folder they named) as a `T`: a missing
/// or malformed file is bad input, with its place.
pub(super) fn read_json<T: for<'de> Deserialize<'de>>(path: &Path, hint: &str) -> Result<T> {
    let b = crate::fsread::read(path).map_err(|e| {
        InputError::new(
            FileLoc::file_only(path),
            format!("cannot read: {e} ({hint})"),
        )
    })?;
    serde_json::from_slice(&b).map_err(|e| {
        Error::from(InputError::new(
            FileLoc::new(path, e.line() as u64, e.column() as u64),
            format!("malformed JSON: {e}"),
        ))
    })
}

/// A sequence loaded and planned, with everything a person should be warned about: the
/// set's and the foregrounds' warnings, then the planner's (Facade reuse).
pub(crate) struct Planned {
    pub seq: Sequence,
    pub plan: Plan,
    pub warnings: Vec<String>,
}

/// Loads the sequence at `path` with `overrides` and plans it: what `run` and `plan` share.
pub(crate) fn load_and_plan(
    path: &Path,
    overrides: &crate::sequence::Overrides,
) -> std::result::Result<Planned, crate::sequence::LoadError> {
    let seq = crate::sequence::load_file(path, overrides)?;
    let plan = crate::plan::plan(&seq);
    let mut warnings: Vec<String> = seq
        .set
        .warnings
        .iter()
        .chain(seq.shots.iter().flat_map(|s| s.foreground.warnings.iter()))
        .map(|w| w.to_string())
        .collect();
    warnings.extend(crate::plan::reuse::warnings(&seq, &plan.facades));
    Ok(Planned {
        seq,
        plan,
        warnings,
    })
}

/// Stores the scenes the plan's tasks render in the cache (so a task can run from the
/// cache alone: another process, a farm node) and returns them, by hash, for this
/// process's tasks.
pub(crate) fn store_scenes(seq: &Sequence, cache: &Cache) -> Result<Scenes> {
    let mut scenes = vec![(seq.set_hash, seq.set.clone())];
    scenes.extend(
        seq.shots
            .iter()
            .map(|s| (s.foreground_hash, s.foreground.clone())),
    );
    scenes.sort_by_key(|(h, _)| *h);
    scenes.dedup_by_key(|(h, _)| *h);
    for (_, scene) in &scenes {
        cache.put_scene(scene)?;
    }
    Ok(Scenes::seeded(scenes))
}

/// The facade binary farm executors run (this one).
fn facade_exe() -> Result<PathBuf> {
    std::env::current_exe().map_err(|e| {
        Error::Io(crate::error::IoError::new(
            IoOp::Read,
            Path::new("/proc/self/exe"),
            e,
        ))
    })
}

/// A run's id: short, unique enough among a cache's runs, safe in job names.
fn run_id() -> String {
    let t = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_millis());
    format!("{:x}{:04x}", t, std::process::id() & 0xffff)
}

/// Runs `plan` into `cache` on the sequence's backend.
fn dispatch(
    seq: &Sequence,
    plan: &Plan,
    cache: &Cache,
    reporter: &mut dyn Reporter,
) -> Result<RunSummary> {
    let scenes = std::sync::Arc::new(store_scenes(seq, cache)?);
    let workers = if seq.run.workers == 0 {
        cores()
    } else {
        seq.run.workers
    };
    // Threads inside each task (render pools): workers x threads stays near the cores.
    let threads = (cores() / workers).max(1);
    let mut exec: Box<dyn Executor> = match seq.run.backend {
        Backend::Local => Box::new(Local::start(cache, &scenes, workers, threads)),
        Backend::Process => Box::new(Process::new(facade_exe()?, cache, workers, threads)),
        Backend::Slurm => Box::new(Slurm::new(
            seq.run.slurm.clone(),
            facade_exe()?,
            cache,
            run_id(),
        )?),
    };
    let opts = DispatchOptions {
        retries: seq.run.retries,
        task_timeout: seq
            .run
            .task_timeout_s
            .map(std::time::Duration::from_secs_f64),
        stop: None,
    };
    Ok(dispatch::run_plan(
        &Origin::of(seq),
        plan,
        cache,
        exec.as_mut(),
        &opts,
        reporter,
    ))
}

pub struct RunResult {
    pub summary: RunSummary,
    pub report_dir: PathBuf,
    /// Failed tasks: id, error, log.
    pub failed: Vec<(String, String, Option<PathBuf>)>,
}

/// An exclusive hold on an output folder (flock on `OUTPUT/.lock`), released when
/// dropped or when the process dies.
pub(crate) struct OutputLock {
    _file: std::fs::File,
}

/// Creates the output folder `dir` if need be and takes its lock, so that two runs (on
/// two caches) can't write into one folder at once: the second is refused.
pub(crate) fn lock_output(dir: &Path) -> Result<OutputLock> {
    let unusable = |source| Error::Output {
        path: dir.to_path_buf(),
        source,
    };
    std::fs::create_dir_all(dir).map_err(unusable)?;
    let lock = dir.join(".lock");
    let Some(file) = crate::cache::try_lock(&lock).map_err(unusable)? else {
        return Err(Error::OutputBusy {
            path: dir.to_path_buf(),
            lock,
        });
    };
    // Writable? (Named as a temporary, so that a sweep removes it if a kill leaves it.)
    let probe = crate::atomic::temporary_path(&dir.join("probe"));
    std::fs::write(&probe, b"").map_err(unusable)?;
    let _ = std::fs::remove_file(&probe);
    Ok(OutputLock { _file: file })
}

/// Removes what killed runs on this host left half-written in the folders a run writes
/// (temporaries of `run.json`, the report's files, the shots' frames).
fn sweep_output(seq: &Sequence) {
    let out = &seq.output;
    let mut dirs = vec![out.clone(), out.join("report"), out.join("report/img")];
    dirs.extend(seq.shots.iter().map(|s| out.join("shots").join(&s.slug)));
    for d in dirs {
        crate::atomic::sweep_stale_temporaries(&d);
    }
}

/// Runs `plan` (the plan of `seq`) into the sequence's cache, telling `reporter` what
/// happens; writes OUTPUT/run.json and, if the report task completed, OUTPUT/report/.
pub fn run_sequence(seq: &Sequence, plan: &Plan, reporter: &mut dyn Reporter) -> Result<RunResult> {
    // The output folder first: a run refused there touches no cache.
    let _output = lock_output(&seq.output)?;
    let cache = Cache::open(&seq.cache)?;
    let _lock = cache.lock()?;
    // What a killed run on this host left half-built is of no use to anyone.
    cache.sweep_stale_tmp();
    sweep_output(seq);
    let summary = dispatch(seq, plan, &cache, reporter)?;
    RunRecord::new(seq, plan, &summary).write(&seq.output)?;

    // The frames stage's frames, under OUTPUT/shots/<shot>/.
    for (task, record) in plan.tasks.iter().zip(&summary.records) {
        if task.key_input.kind == TaskKind::FrameChunk
            && matches!(record.status, Status::Run | Status::Cached)
            && let Some(shot) = seq
                .shots
                .iter()
                .find(|s| Some(&s.name) == task.shot.as_ref())
        {
            cache.copy_outputs_to(&task.key, &seq.output.join("shots").join(&shot.slug))?;
        }
    }
    let report_dir = seq.output.join("report");
    if let Some(r) = summary.records.last()
        && r.kind == TaskKind::Report
        && matches!(r.status, Status::Run | Status::Cached)
    {
        cache.copy_outputs_to(&r.key, &report_dir)?;
    }
    let failed = summary
        .records
        .iter()
        .filter(|r| r.status == Status::Failed)
        .map(|r| {
            (
                r.id.clone(),
                r.error.clone().unwrap_or_default(),
                r.log.clone(),
            )
        })
        .collect();
    Ok(RunResult {
        summary,
        report_dir,
        failed,
    })
}
