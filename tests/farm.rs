//! Tasks that need only the cache, and the `process` executor: the same plan, keys and
//! cache under another executor give the same results, and a crash in one task fails
//! that task alone. (The Slurm executor's tests are in `slurm`.)

use crate::common::*;
use facade::plan::{self, TaskKind};
use facade::sequence::{self, Overrides};
use std::collections::BTreeMap;
use std::path::Path;

/// The orchestrator tests' shot, its references capped low (only their equality
/// matters here).
pub fn shot() -> String {
    crate::orchestrator::SHOT_A.replace("spp: 2 }", "spp: 2, max_spp: 8 }")
}

/// A small sequence on the Cornell box: 24 capture tiles, one shot with a Facade, and
/// `shots` more.
pub fn sequence_text(shots: &str) -> String {
    format!(
        "sequence: farm\nset: set.yaml\nfacades:\n  - {{ name: box, at: [0, 0, 0], resolution: 16, tiles: 2, spp: 2, mesh: \"adaptive:0.01\" }}\nshots:\n{}{shots}",
        shot()
    )
}

pub fn planned(dir: &Path) -> plan::Plan {
    let seq = sequence::load_file(&dir.join("seq.yaml"), &Overrides::default())
        .unwrap_or_else(|e| panic!("{}", facade::cli::Error::from(e).report()));
    plan::plan(&seq)
}

/// Every entry's outputs, by key then file.
pub fn entry_outputs(cache: &Path) -> BTreeMap<String, BTreeMap<String, Vec<u8>>> {
    let mut out = BTreeMap::new();
    for e in std::fs::read_dir(cache.join("entries")).unwrap() {
        let e = e.unwrap();
        let mut files = BTreeMap::new();
        let mut stack = vec![e.path().join("out")];
        while let Some(d) = stack.pop() {
            for f in std::fs::read_dir(&d).unwrap() {
                let p = f.unwrap().path();
                if p.is_dir() {
                    stack.push(p);
                } else {
                    let rel = p.strip_prefix(e.path()).unwrap().display().to_string();
                    files.insert(rel, std::fs::read(&p).unwrap());
                }
            }
        }
        out.insert(e.file_name().to_string_lossy().into_owned(), files);
    }
    out
}

/// The kinds whose outputs hold measured CPU time (the costs): equal across runs only
/// in what they decide, not byte for byte.
pub fn times_in_outputs(kind: TaskKind) -> bool {
    matches!(
        kind,
        TaskKind::ShotMetrics | TaskKind::Report | TaskKind::FacadeSelect
    )
}

/// Asserts that two caches hold the same entries, byte-identical except for the costs
/// measured into metrics and reports (their verdicts must agree).
pub fn assert_same_entries(plan: &plan::Plan, a: &Path, b: &Path) {
    let (ea, eb) = (entry_outputs(a), entry_outputs(b));
    assert_eq!(
        ea.keys().collect::<Vec<_>>(),
        eb.keys().collect::<Vec<_>>(),
        "the same keys"
    );
    let kinds: BTreeMap<String, TaskKind> = plan
        .tasks
        .iter()
        .map(|t| (t.key.hex(), t.key_input.kind))
        .collect();
    let mut compared = 0;
    for (k, files) in &ea {
        let kind = kinds[k];
        if times_in_outputs(kind) {
            assert_eq!(
                files.keys().collect::<Vec<_>>(),
                eb[k].keys().collect::<Vec<_>>()
            );
            if kind == TaskKind::ShotMetrics {
                let v = |f: &BTreeMap<String, Vec<u8>>| {
                    let j: serde_json::Value =
                        serde_json::from_slice(&f["out/metrics.json"]).unwrap();
                    (j["verdict"].clone(), j["bias_relmse"].clone())
                };
                assert_eq!(v(files), v(&eb[k]), "{k}: verdict and bias");
            }
        } else {
            assert!(files == &eb[k], "{kind:?} entry {k} differs");
            compared += 1;
        }
    }
    assert!(compared > 30, "only {compared} entries compared");
}

#[test]
fn every_task_runs_from_the_cache_alone() {
    let dir = sequence_dir("farm_cache_only", &sequence_text(""));
    facade_ok(&dir, &["run", "seq.yaml", "--output", "out"]);
    let plan = planned(&dir);
    let before = entry_outputs(&dir.join(".facade-cache"));
    // The set, its sequence and everything they name are gone: only the cache is left.
    for f in ["set.yaml", "seq.yaml"] {
        std::fs::rename(dir.join(f), dir.join(format!("{f}.gone"))).unwrap();
    }
    let mut kinds_run = std::collections::BTreeSet::new();
    for t in &plan.tasks {
        // One task of each kind (the first), which covers set and foreground renders.
        if !kinds_run.insert(t.key_input.kind) {
            continue;
        }
        let entry = dir.join(".facade-cache/entries").join(t.key.hex());
        std::fs::remove_dir_all(&entry).unwrap();
        facade_ok(
            &dir,
            &["task", "run", &t.key.hex(), "--cache", ".facade-cache"],
        );
        let after = entry_outputs(&dir.join(".facade-cache"));
        // Metrics read the upstream's measured times, and some upstream just ran again.
        if !times_in_outputs(t.key_input.kind) {
            assert!(
                after[&t.key.hex()] == before[&t.key.hex()],
                "{}: same inputs, same bytes",
                t.id
            );
        }
        let status = read_json(
            &dir.join(".facade-cache/status")
                .join(format!("{}.json", t.key.hex())),
        );
        assert_eq!(status["state"], "done", "{}", t.id);
    }
    assert_eq!(kinds_run.len(), 7, "{kinds_run:?}");
    // So does the report, from the cache alone.
    facade_ok(&dir, &["report", "out"]);
}

#[test]
fn a_report_rebuild_that_fails_keeps_the_cached_report() {
    let dir = sequence_dir("farm_report_keep", &sequence_text(""));
    facade_ok(&dir, &["run", "seq.yaml", "--output", "out"]);
    let plan = planned(&dir);
    let report = plan.tasks.last().unwrap();
    let metrics = plan
        .tasks
        .iter()
        .find(|t| t.key_input.kind == TaskKind::ShotMetrics)
        .unwrap();
    let m = dir
        .join(".facade-cache/entries")
        .join(metrics.key.hex())
        .join("out/metrics.json");
    std::fs::write(&m, b"{}").unwrap();
    let o = facade_exits(&dir, &["report", "out"], 1);
    assert!(o.stderr.contains("corrupt"), "{}", o.stderr);
    let entry = dir.join(".facade-cache/entries").join(report.key.hex());
    assert!(
        entry.join("manifest.json").is_file(),
        "the cached report entry is still in place"
    );
}

#[test]
fn the_process_backend_gives_the_local_backends_entries() {
    let dir = sequence_dir("farm_process", &sequence_text(""));
    facade_ok(
        &dir,
        &["run", "seq.yaml", "--output", "local", "--cache", "c-local"],
    );
    let o = facade_ok(
        &dir,
        &[
            "run",
            "seq.yaml",
            "--output",
            "proc",
            "--cache",
            "c-proc",
            "--backend",
            "process",
            "--workers",
            "2",
        ],
    );
    assert!(o.stderr.contains("0 failed"), "{}", o.stderr);
    assert_same_entries(&planned(&dir), &dir.join("c-local"), &dir.join("c-proc"));
    let run = run_record(&dir.join("proc"));
    assert_eq!(run["tasks"]["failed"], 0);
}

#[test]
fn under_the_process_backend_a_crashing_task_fails_alone() {
    let dir = sequence_dir("farm_abort", &sequence_text(""));
    let crash = "validation_render/sh010/10/facade";
    let o = Ran::of(
        facade_command(
            &dir,
            &["run", "seq.yaml", "--output", "out", "--backend", "process"],
        )
        .env("FACADE_INJECT_ABORT", crash),
    )
    .exits(1);
    let run = run_record(&dir.join("out"));
    let r = task_record(&run, crash);
    assert_eq!(r["status"], "failed", "{}", o.stderr);
    assert_eq!(r["attempts"], 2, "retried once");
    assert!(
        r["error"].as_str().unwrap().contains("signal 6"),
        "the abort is named: {r}"
    );
    assert_eq!(task_record(&run, "shot_metrics/sh010")["status"], "skipped");
    assert_eq!(
        task_record(&run, "validation_render/sh010/1/facade")["status"],
        "run"
    );
    assert_eq!(run["tasks"]["failed"], 1);
    // Nothing half-built is left as an entry, and a rerun completes the rest.
    let o = facade_ok(
        &dir,
        &["run", "seq.yaml", "--output", "out", "--backend", "process"],
    );
    let run = run_record(&dir.join("out"));
    assert_eq!(run["tasks"]["failed"], 0, "{}", o.stderr);
    assert!(
        run["tasks"]["run"].as_u64().unwrap() <= 4,
        "only what was missing: {}",
        run["tasks"]
    );
}

#[test]
fn names_from_yaml_never_reach_a_shell() {
    let evil = [
        "a; touch pwned-semicolon",
        "$(touch pwned-subst)",
        "`touch pwned-backtick`",
        "x' ; touch pwned-quote ; '",
    ];
    let shots: String = evil
        .iter()
        .map(|n| {
            shot()
                .replace("name: sh010", &format!("name: {:?}", n))
                .replace("frames: [1, 10]", "frames: [1, 1]")
        })
        .collect();
    let dir = sequence_dir("farm_names", &sequence_text(&shots));
    facade_ok(
        &dir,
        &["run", "seq.yaml", "--output", "out", "--backend", "process"],
    );
    for d in [dir.to_path_buf(), dir.join("out"), std::env::temp_dir()] {
        for e in std::fs::read_dir(&d).unwrap() {
            let name = e.unwrap().file_name().to_string_lossy().into_owned();
            assert!(!name.starts_with("pwned"), "{}: {name}", d.display());
        }
    }
    let run = run_record(&dir.join("out"));
    assert_eq!(run["tasks"]["failed"], 0);
}

#[test]
fn two_writers_of_one_key_leave_one_whole_entry() {
    let dir = sequence_dir("farm_two_writers", &sequence_text(""));
    facade_ok(&dir, &["run", "seq.yaml", "--output", "out"]);
    let plan = planned(&dir);
    let t = plan
        .tasks
        .iter()
        .find(|t| t.key_input.kind == TaskKind::ValidationRender)
        .unwrap();
    let before = entry_outputs(&dir.join(".facade-cache"));
    for _ in 0..3 {
        std::fs::remove_dir_all(dir.join(".facade-cache/entries").join(t.key.hex())).unwrap();
        let args = ["task", "run", &t.key.hex(), "--cache", ".facade-cache"];
        let (a, b) = (spawn_facade(&dir, &args), spawn_facade(&dir, &args));
        for c in [a, b] {
            let o = c.wait_with_output().unwrap();
            assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        }
        let after = entry_outputs(&dir.join(".facade-cache"));
        assert!(after == before, "one whole entry, the same bytes");
    }
    let o = facade_ok(&dir, &["run", "seq.yaml", "--output", "out"]);
    assert!(!o.stderr.contains("corrupt"), "{}", o.stderr);
    assert_eq!(run_record(&dir.join("out"))["tasks"]["run"], 0);
}

#[test]
fn a_set_that_places_a_facade_is_refused_where_the_sequence_names_it() {
    let dir = sequence_dir("farm_set_facade", &sequence_text(""));
    facade_ok(
        &dir,
        &[
            "bake",
            "set.yaml",
            "--at",
            "0,0,0",
            "--res",
            "8",
            "--spp",
            "1",
            "--mesh",
            "uniform:2",
            "--out",
            "asset",
        ],
    );
    let set = std::fs::read_to_string(dir.join("set.yaml")).unwrap();
    std::fs::write(
        dir.join("set.yaml"),
        format!("{set}\nfacade: {{ asset: asset, mode: lighting }}\n"),
    )
    .unwrap();
    for cmd in ["plan", "run"] {
        let o = facade_exits(&dir, &[cmd, "seq.yaml", "--output", "out"], 2);
        assert!(
            o.stderr.contains("seq.yaml:2:") && o.stderr.contains("places a Facade"),
            "{cmd}: {}",
            o.stderr
        );
    }
    assert!(!dir.join(".facade-cache").exists(), "nothing written");
}
