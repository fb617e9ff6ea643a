//! The orchestrator's commands: `run`, `plan`, `task run`, `cache du|gc`. Glue between the
//! sequence loader, the planner, the cache, the scheduler and the reporters.

use crate::cache::Cache;
use crate::error::{Error, FileLoc, Result};
use crate::exec::runner::{self, Commit, Reporter, RunOptions, RunSummary, Status, TaskSpec};
use crate::hash::TaskKey;
use crate::plan::{self, KeyInput, Plan, TaskKind};
use crate::sequence::{self, Overrides, Sequence};
use serde::Serialize;
use std::collections::{BTreeMap, HashSet};
use std::path::{Path, PathBuf};

/// The embedded demo sequence and its set.
pub const DEMO_SEQUENCE: &str = include_str!("../jobs/demo/sequence.yaml");
pub const DEMO_SET: &str = include_str!("../jobs/demo/street.yaml");

/// Writes the embedded demo into `dir` (unchanged files are left alone) and returns the
/// sequence path.
pub fn materialise_demo(dir: &Path) -> Result<PathBuf> {
    std::fs::create_dir_all(dir).map_err(|e| Error::output(dir, e))?;
    for (name, text) in [("sequence.yaml", DEMO_SEQUENCE), ("street.yaml", DEMO_SET)] {
        let p = dir.join(name);
        if std::fs::read_to_string(&p).ok().as_deref() != Some(text) {
            crate::atomic::write_bytes_atomically(&p, text.as_bytes())
                .map_err(|e| Error::output(&p, e))?;
        }
    }
    Ok(dir.join("sequence.yaml"))
}

pub fn cores() -> usize {
    std::thread::available_parallelism().map_or(1, |n| n.get())
}

/// `run.json`: what other tools read of a run (schema in docs/orchestrator.md).
#[derive(Serialize)]
struct RunRecord<'a> {
    sequence: &'a str,
    tasks: Counts,
    by_kind: BTreeMap<&'static str, Counts>,
    wall_seconds: f64,
    cache: String,
    facades: &'a [plan::FacadeUse],
    records: &'a [runner::TaskRecord],
}

#[derive(Serialize, Default, Clone, Copy)]
struct Counts {
    planned: usize,
    run: usize,
    cached: usize,
    failed: usize,
    skipped: usize,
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

pub struct RunResult {
    pub summary: RunSummary,
    pub report_dir: PathBuf,
    pub failed: Vec<(String, String, Option<PathBuf>)>,
}

/// Runs `plan` (the plan of `seq`) into the sequence's cache, telling `reporter` what
/// happens; writes OUTPUT/run.json and, if the report task completed, OUTPUT/report/.
pub fn run_sequence(seq: &Sequence, plan: &Plan, reporter: &mut dyn Reporter) -> Result<RunResult> {
    std::fs::create_dir_all(&seq.output).map_err(|e| {
        Error::argument(
            "--output",
            format!(
                "cannot create the output folder {}: {e}",
                seq.output.display()
            ),
        )
    })?;
    let probe = seq.output.join(format!(".probe-{}", std::process::id()));
    std::fs::write(&probe, b"").map_err(|e| {
        Error::argument(
            "--output",
            format!(
                "the output folder {} is not writable: {e}",
                seq.output.display()
            ),
        )
    })?;
    let _ = std::fs::remove_file(&probe);
    let cache = Cache::open(&seq.cache)?;
    let _lock = cache.lock()?;
    let workers = if seq.run.workers == 0 {
        cores()
    } else {
        seq.run.workers
    };
    let opts = RunOptions {
        workers,
        retries: seq.run.retries,
        threads_per_task: (cores() / workers).max(1),
    };
    let summary = runner::run_plan(seq, plan, &cache, &opts, reporter);

    let mut counts = Counts::default();
    let mut by_kind: BTreeMap<&'static str, Counts> = TaskKind::ALL
        .iter()
        .map(|k| (k.name(), Counts::default()))
        .collect();
    for r in &summary.records {
        counts.add(r.status);
        by_kind.get_mut(r.kind.name()).unwrap().add(r.status);
    }
    let record = RunRecord {
        sequence: &seq.name,
        tasks: counts,
        by_kind,
        wall_seconds: summary.wall_seconds,
        cache: std::fs::canonicalize(&seq.cache)
            .unwrap_or_else(|_| seq.cache.clone())
            .display()
            .to_string(),
        facades: &plan.facades,
        records: &summary.records,
    };
    let run_json = seq.output.join("run.json");
    crate::atomic::write_bytes_atomically(&run_json, &serde_json::to_vec_pretty(&record).unwrap())
        .map_err(|e| Error::output(&run_json, e))?;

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

/// How a task stands before a run: cached, or to run and why.
#[derive(Debug, Serialize)]
pub struct PlannedTask {
    pub id: String,
    pub kind: TaskKind,
    pub key: TaskKey,
    pub status: &'static str,
    pub why: Option<String>,
    pub upstream: Vec<TaskKey>,
}

/// Explains a rebuild: which fields of the key's inputs differ from the last run of the
/// same task (its spec in the cache, found by id).
fn why(now: &KeyInput, before: Option<&KeyInput>) -> String {
    let Some(b) = before else {
        return "never run with this cache".into();
    };
    let mut out = Vec::new();
    if now.version != b.version {
        out.push(format!("code version {} -> {}", b.version, now.version));
    }
    if let (serde_json::Value::Object(x), serde_json::Value::Object(y)) = (&now.params, &b.params) {
        for (k, v) in x {
            if y.get(k) != Some(v) {
                out.push(format!(
                    "parameter `{k}` {} -> {v}",
                    y.get(k).map_or("unset".to_string(), |p| p.to_string())
                ));
            }
        }
    }
    for (k, v) in &now.inputs {
        if b.inputs.get(k) != Some(v) {
            out.push(format!(
                "input `{k}` changed (content {} -> {})",
                b.inputs.get(k).map_or("none".into(), |h| h.short()),
                v.short()
            ));
        }
    }
    if now.upstream != b.upstream {
        out.push("an upstream task changed".into());
    }
    if out.is_empty() {
        "the entry is missing or was corrupt".into()
    } else {
        out.join("; ")
    }
}

pub fn plan_status(seq: &Sequence, plan: &Plan) -> Result<Vec<PlannedTask>> {
    let cache = if seq.cache.exists() {
        Some(Cache::open(&seq.cache)?)
    } else {
        None
    };
    // The last spec written for each task id (what ran before), to explain rebuilds.
    let mut last: BTreeMap<String, KeyInput> = BTreeMap::new();
    if let Some(c) = &cache {
        let this = std::fs::canonicalize(&seq.path).unwrap_or_default();
        for spec in c.specs::<TaskSpec>() {
            if spec.sequence == this {
                last.insert(spec.id.clone(), spec.hash);
            }
        }
    }
    Ok(plan
        .tasks
        .iter()
        .map(|t| {
            let cached = cache.as_ref().is_some_and(|c| c.contains(&t.key));
            PlannedTask {
                id: t.id.clone(),
                kind: t.hash.kind,
                key: t.key,
                status: if cached { "cached" } else { "to run" },
                why: (!cached).then(|| why(&t.hash, last.get(&t.id))),
                upstream: t.hash.upstream.clone(),
            }
        })
        .collect())
}

pub fn print_plan(seq: &Sequence, plan: &Plan, format: &str) -> Result<String> {
    let status = plan_status(seq, plan)?;
    let mut s = String::new();
    use std::fmt::Write as _;
    match format {
        "json" => {
            #[derive(Serialize)]
            struct Out<'a> {
                sequence: &'a str,
                counts: BTreeMap<&'static str, usize>,
                facades: &'a [plan::FacadeUse],
                tasks: &'a [PlannedTask],
            }
            let counts = plan
                .counts()
                .into_iter()
                .map(|(k, v)| (k.name(), v))
                .collect();
            s = serde_json::to_string_pretty(&Out {
                sequence: &seq.name,
                counts,
                facades: &plan.facades,
                tasks: &status,
            })
            .unwrap();
        }
        "dot" => {
            let _ = writeln!(s, "digraph \"{}\" {{\n  rankdir=LR;", seq.name);
            for (i, t) in status.iter().enumerate() {
                let colour = if t.status == "cached" {
                    "grey"
                } else {
                    "black"
                };
                let _ = writeln!(
                    s,
                    "  t{i} [label=\"{}\\n{}\" color={colour}];",
                    t.id,
                    t.key.short()
                );
            }
            for (i, t) in plan.tasks.iter().enumerate() {
                for u in &t.upstream {
                    let _ = writeln!(s, "  t{u} -> t{i};");
                }
            }
            let _ = writeln!(s, "}}");
        }
        _ => {
            let _ = writeln!(
                s,
                "sequence {} ({} tasks; cache {})",
                seq.name,
                plan.tasks.len(),
                seq.cache.display()
            );
            for (k, n) in plan.counts() {
                let cached = status
                    .iter()
                    .filter(|t| t.kind == k && t.status == "cached")
                    .count();
                let _ = writeln!(s, "  {:18} {n:6} ({cached} cached)", k.name());
            }
            let _ = writeln!(s, "facades:");
            for f in &plan.facades {
                let _ = writeln!(
                    s,
                    "  {} at ({:.3}, {:.3}, {:.3}){}: {}",
                    f.facade,
                    f.at[0],
                    f.at[1],
                    f.at[2],
                    if f.auto { " [auto]" } else { "" },
                    f.shots.join(", ")
                );
                for r in &f.reasons {
                    let _ = writeln!(s, "    {r}");
                }
            }
            let _ = writeln!(s, "tasks:");
            for t in &status {
                let _ = writeln!(
                    s,
                    "  {} {:7} {}{}",
                    t.key.short(),
                    t.status,
                    t.id,
                    t.why.as_ref().map_or(String::new(), |w| format!("  ({w})"))
                );
            }
        }
    }
    Ok(s)
}

fn parse_key(key: &str) -> Result<TaskKey> {
    TaskKey::parse(key).ok_or_else(|| {
        Error::argument(
            "KEY",
            format!("expected a 64-digit hex task key, found `{key}`"),
        )
    })
}

/// A task as the cache describes it, with the sequence it was planned from, loaded as it
/// was then (same quality) and checked to read the same set.
struct Stored {
    spec: TaskSpec,
    seq: Sequence,
}

fn stored(cache: &Cache, key: &TaskKey) -> Result<Stored> {
    let spec: TaskSpec = cache.read_spec(key)?;
    let seq = sequence::load_file(
        &spec.sequence,
        &Overrides {
            quality: Some(spec.quality.clone()),
            ..Default::default()
        },
    )?;
    if let Some(h) = spec.hash.inputs.get("set")
        && *h != seq.set_hash
    {
        return Err(Error::input(
            FileLoc::file_only(&seq.set_path),
            format!(
                "the set changed since task {} was planned; plan the sequence again",
                spec.id
            ),
        ));
    }
    Ok(Stored { spec, seq })
}

/// `facade task run KEY --cache DIR`.
pub fn task_run(key: &str, cache_dir: &Path, threads: usize) -> Result<runner::TaskRecord> {
    let key = parse_key(key)?;
    let cache = Cache::open(cache_dir)?;
    let Stored { spec, seq } = stored(&cache, &key)?;
    let (upstream, transitive) = runner::inputs_from_cache(&cache, &spec)
        .map_err(|e| Error::argument("KEY", e.to_string()))?;
    let m = runner::run_one(
        &seq,
        &cache,
        &spec,
        upstream,
        transitive,
        threads,
        Commit::New,
    )?;
    Ok(runner::TaskRecord {
        key,
        id: spec.id,
        kind: spec.hash.kind,
        status: Status::Run,
        early_cutoff: false,
        attempts: 1,
        wall_seconds: m.wall_seconds,
        cpu_seconds: m.cpu_seconds,
        error: None,
        log: Some(cache.manifest_path(&key)),
    })
}

/// Keys a set of sequences needs (for `cache gc`).
pub fn needed_keys(seqs: &[Sequence]) -> HashSet<TaskKey> {
    seqs.iter()
        .flat_map(|s| plan::plan(s).tasks.into_iter().map(|t| t.key))
        .collect()
}

fn read_json(path: &Path) -> Result<serde_json::Value> {
    let b = std::fs::read(path).map_err(|e| {
        Error::input(
            FileLoc::file_only(path),
            format!("cannot read: {e} (is this a run's output folder?)"),
        )
    })?;
    serde_json::from_slice(&b).map_err(|e| {
        Error::input(
            FileLoc::new(path, e.line() as u64, e.column() as u64),
            format!("malformed JSON: {e}"),
        )
    })
}

/// `facade report OUTPUT`: runs the report task again from the cached metrics (no
/// rendering) and copies it to OUTPUT/report/. A failed rebuild changes nothing.
pub fn rebuild_report(output: &Path) -> Result<PathBuf> {
    let run = read_json(&output.join("run.json"))?;
    let cache = Cache::open(Path::new(run["cache"].as_str().unwrap_or(".facade-cache")))?;
    let _lock = cache.lock()?;
    let record = run["records"]
        .as_array()
        .and_then(|r| r.iter().find(|r| r["kind"] == "report"))
        .ok_or_else(|| {
            Error::input(
                FileLoc::file_only(&output.join("run.json")),
                "the run has no report task",
            )
        })?;
    let key = TaskKey::parse(record["key"].as_str().unwrap_or(""))
        .ok_or_else(|| Error::Internal("bad report key in run.json".into()))?;
    // The new entry replaces the cached one only once it is whole: if the rebuild fails,
    // the cache keeps the old report.
    let Stored { spec, seq } = stored(&cache, &key)?;
    let (upstream, transitive) = runner::inputs_from_cache(&cache, &spec).map_err(|e| {
        Error::Internal(format!(
            "cannot rebuild the report from the cache {}: {e}",
            cache.root().display()
        ))
    })?;
    runner::run_one(
        &seq,
        &cache,
        &spec,
        upstream,
        transitive,
        0,
        Commit::Replace,
    )?;
    let dir = output.join("report");
    cache.copy_outputs_to(&key, &dir)?;
    Ok(dir)
}

/// `facade report --compare RUN_A RUN_B`: per-shot cost and error deltas.
pub fn compare_reports(a: &Path, b: &Path) -> Result<String> {
    let (ra, rb) = (
        read_json(&a.join("report/report.json"))?,
        read_json(&b.join("report/report.json"))?,
    );
    use std::fmt::Write as _;
    let mut s = String::new();
    let f = |v: &serde_json::Value| v.as_f64();
    let d = |x: Option<f64>, y: Option<f64>, p: usize| match (x, y) {
        (Some(x), Some(y)) => format!("{x:.p$} -> {y:.p$} ({:+.p$})", y - x),
        (x, y) => format!(
            "{} -> {}",
            x.map_or("-".into(), |v| format!("{v:.p$}")),
            y.map_or("-".into(), |v| format!("{v:.p$}"))
        ),
    };
    let _ = writeln!(s, "{} vs {}", a.display(), b.display());
    let (ta, tb) = (&ra["totals"], &rb["totals"]);
    let _ = writeln!(
        s,
        "total with the full set  {} core-s",
        d(
            f(&ta["projected_cost_full_core_s"]),
            f(&tb["projected_cost_full_core_s"]),
            1
        )
    );
    let _ = writeln!(
        s,
        "total with Facades       {} core-s",
        d(
            f(&ta["projected_cost_with_facades_core_s"]),
            f(&tb["projected_cost_with_facades_core_s"]),
            1
        )
    );
    let _ = writeln!(
        s,
        "savings                  {} %",
        d(f(&ta["savings_percent"]), f(&tb["savings_percent"]), 1)
    );
    let shots_b = rb["shots"].as_array().cloned().unwrap_or_default();
    for sa in ra["shots"].as_array().into_iter().flatten() {
        let name = sa["name"].as_str().unwrap_or("?");
        match shots_b.iter().find(|x| x["name"] == sa["name"]) {
            None => {
                let _ = writeln!(s, "{name}: only in {}", a.display());
            }
            Some(sb) => {
                let _ = writeln!(
                    s,
                    "{name}: cost/frame Facade {} core-s, full {} core-s, savings {} %, bias {}",
                    d(
                        f(&sa["cost_per_frame_facade_core_s"]),
                        f(&sb["cost_per_frame_facade_core_s"]),
                        3
                    ),
                    d(
                        f(&sa["cost_per_frame_full_core_s"]),
                        f(&sb["cost_per_frame_full_core_s"]),
                        3
                    ),
                    d(f(&sa["savings_percent"]), f(&sb["savings_percent"]), 1),
                    d(f(&sa["bias_relmse"]), f(&sb["bias_relmse"]), 4)
                );
            }
        }
    }
    for sb in &shots_b {
        if !ra["shots"]
            .as_array()
            .into_iter()
            .flatten()
            .any(|x| x["name"] == sb["name"])
        {
            let _ = writeln!(
                s,
                "{}: only in {}",
                sb["name"].as_str().unwrap_or("?"),
                b.display()
            );
        }
    }
    Ok(s)
}
