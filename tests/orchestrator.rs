//! The orchestrator: keys, plan, cache, incremental rebuilds, reuse, task run, bad input.

use crate::common::*;
use facade::exec::runner::Status;
use facade::plan::{self, TaskKind};
use facade::sequence::{self, Overrides};
use std::collections::BTreeMap;
use std::os::unix::process::ExitStatusExt;
use std::path::Path;
use std::time::{Duration, Instant};

pub const SHOT_A: &str = "  - name: sh010
    frames: [1, 10]
    camera:
      keys:
        - { frame: 1, position: [0, 0, 0.2], look_at: [0, 0, -1], fov: 50 }
        - { frame: 10, position: [0.02, 0, 0.2], look_at: [0, 0, -1], fov: 50 }
    foreground:
      materials: { grey: { diffuse: [0.6, 0.6, 0.6] } }
      objects: [{ shape: sphere, subdivisions: 2, material: grey, transform: { scale: 0.1, translate: [0, 0, -0.5] } }]
    facade: box
    mode: lighting
    validate: { frames: [first, last], resolution_scale: 0.1, spp: 2 }
";

const SHOT_B: &str = "  - name: sh020
    frames: [1, 5]
    camera: { position: [0, 0, 0.2], look_at: [0.5, 0, -1], fov: 40 }
    foreground:
      materials: { red: { diffuse: [0.8, 0.1, 0.1] } }
      objects: [{ shape: cube, material: red, transform: { scale: 0.1, translate: [0.2, -0.3, -0.4] } }]
    facade: box
    mode: lighting
    validate: { frames: [first], resolution_scale: 0.1, spp: 2 }
";

fn sequence_text(shots: &str) -> String {
    format!(
        "sequence: test\nset: set.yaml\nfacades:\n  - {{ name: box, at: [0, 0, 0], resolution: 16, tiles: 2, spp: 2, mesh: \"adaptive:0.01\" }}\nshots:\n{shots}"
    )
}

fn load(dir: &Path, file: &str) -> sequence::Sequence {
    sequence::load_file(
        &dir.join(file),
        &Overrides {
            output: Some(dir.join("out")),
            workers: Some(2),
            ..Default::default()
        },
    )
    .unwrap_or_else(|e| panic!("{}", facade::cli::Error::from(e).report()))
}

fn keys(dir: &Path, file: &str) -> BTreeMap<String, facade::hash::TaskKey> {
    plan::plan(&load(dir, file))
        .tasks
        .into_iter()
        .map(|t| (t.id, t.key))
        .collect()
}

/// Runs and returns the count of tasks per status, and per kind that ran.
fn run(dir: &Path, file: &str) -> (BTreeMap<&'static str, usize>, BTreeMap<TaskKind, usize>) {
    let seq = load(dir, file);
    let plan = plan::plan(&seq);
    let r = facade::commands::run::run_sequence(&seq, &plan, &mut facade::exec::runner::Silent)
        .unwrap();
    assert!(r.failed.is_empty(), "failed: {:?}", r.failed);
    let mut by_status = BTreeMap::new();
    let mut ran = BTreeMap::new();
    for rec in &r.summary.records {
        let s = match rec.status {
            Status::Run => "run",
            Status::Cached if rec.early_cutoff => "early",
            Status::Cached => "cached",
            Status::Failed => "failed",
            Status::Skipped => "skipped",
        };
        *by_status.entry(s).or_insert(0) += 1;
        if rec.status == Status::Run {
            *ran.entry(rec.kind).or_insert(0) += 1;
        }
    }
    (by_status, ran)
}

#[test]
fn keys_depend_on_meaning_not_on_writing() {
    let base = sequence_text(&format!("{SHOT_A}{SHOT_B}"));
    let dir = sequence_dir("orch_keys", &base);
    let k0 = keys(&dir, "seq.yaml");
    // Comments, blank lines, flow vs block style and key order: no key changes.
    let reformatted = base
        .replace("sequence: test\n", "# a comment\nsequence: test   # trailing\n\n")
        .replace("{ frame: 1, position: [0, 0, 0.2], look_at: [0, 0, -1], fov: 50 }", "\n            fov: 50\n            look_at: [0, 0, -1.0]\n            frame: 1\n            position: [0, 0, 0.2]");
    std::fs::write(dir.join("reformatted.yaml"), &reformatted).unwrap();
    assert_eq!(keys(&dir, "reformatted.yaml"), k0);
    // The set file reformatted (comments, names) is the same set.
    let set = std::fs::read_to_string(dir.join("set.yaml"))
        .unwrap()
        .replace("name: floor", "name: the-floor")
        .replace("objects:\n", "# objects\nobjects:\n");
    std::fs::write(dir.join("set2.yaml"), set).unwrap();
    std::fs::write(
        dir.join("seq-set2.yaml"),
        base.replace("set: set.yaml", "set: set2.yaml"),
    )
    .unwrap();
    assert_eq!(keys(&dir, "seq-set2.yaml"), k0);
    // An unrelated shot (sh020 removed) leaves sh010's and the Facade's keys alone.
    std::fs::write(dir.join("only-a.yaml"), sequence_text(SHOT_A)).unwrap();
    let ka = keys(&dir, "only-a.yaml");
    for (id, k) in &ka {
        if !id.starts_with("report/") && !id.starts_with("shot_metrics/") {
            assert_eq!(
                Some(k),
                k0.get(id),
                "{id} changed when another shot was removed"
            );
        }
    }
    // A capture tile's key holds no shot data: moving a shot's camera changes only that
    // shot's renders.
    std::fs::write(
        dir.join("moved.yaml"),
        base.replace("look_at: [0.5, 0, -1]", "look_at: [0.4, 0, -1]"),
    )
    .unwrap();
    let km = keys(&dir, "moved.yaml");
    for (id, k) in &km {
        let changed = k0.get(id) != Some(k);
        let expected = id.starts_with("validation_render/sh020")
            || id == "shot_metrics/sh020"
            || id.starts_with("report/");
        assert_eq!(changed, expected, "{id}: changed {changed}");
    }
}

#[test]
fn reruns_rebuild_only_what_a_change_touches() {
    let dir = sequence_dir(
        "orch_incremental",
        &sequence_text(&format!("{SHOT_A}{SHOT_B}")),
    );
    let (first, _) = run(&dir, "seq.yaml");
    let planned = plan::plan(&load(&dir, "seq.yaml")).tasks.len();
    assert_eq!(first.get("run"), Some(&planned), "{first:?}");

    let (noop, _) = run(&dir, "seq.yaml");
    assert_eq!(
        noop.get("cached"),
        Some(&planned),
        "a no-op rerun runs nothing: {noop:?}"
    );

    // One shot's foreground: that shot's renders, its metrics and the report.
    let text = std::fs::read_to_string(dir.join("seq.yaml")).unwrap();
    std::fs::write(
        dir.join("seq.yaml"),
        text.replace("diffuse: [0.8, 0.1, 0.1]", "diffuse: [0.7, 0.1, 0.1]"),
    )
    .unwrap();
    let (_, ran) = run(&dir, "seq.yaml");
    assert_eq!(
        ran,
        BTreeMap::from([
            (TaskKind::ValidationRender, 2),
            (TaskKind::ShotMetrics, 1),
            (TaskKind::Report, 1)
        ])
    );

    // Validation settings only: no capture, no meshing.
    let text = std::fs::read_to_string(dir.join("seq.yaml")).unwrap();
    std::fs::write(
        dir.join("seq.yaml"),
        text.replacen("spp: 2 }", "spp: 3 }", 1),
    )
    .unwrap();
    let (_, ran) = run(&dir, "seq.yaml");
    assert!(
        !ran.contains_key(&TaskKind::CaptureTile)
            && !ran.contains_key(&TaskKind::MeshFace)
            && !ran.contains_key(&TaskKind::FacadeAsset),
        "{ran:?}"
    );
    assert_eq!(
        ran.get(&TaskKind::ValidationRender),
        Some(&4),
        "sh010's two frames, both variants"
    );

    // Editing the set reruns its Facade and every validation of the shots using it...
    let set = std::fs::read_to_string(dir.join("set.yaml")).unwrap();
    std::fs::write(
        dir.join("set.yaml"),
        set.replace(
            "emission: [18.387, 13.9873, 6.75357]",
            "emission: [18, 14, 7]",
        ),
    )
    .unwrap();
    let (_, ran) = run(&dir, "seq.yaml");
    assert_eq!(ran.get(&TaskKind::CaptureTile), Some(&24));
    assert_eq!(ran.get(&TaskKind::FacadeAsset), Some(&1));
    assert_eq!(ran.get(&TaskKind::ValidationRender), Some(&6));
}

#[test]
fn a_set_change_that_changes_no_pixel_stops_at_the_capture() {
    let dir = sequence_dir("orch_early_cutoff", &sequence_text(SHOT_A));
    run(&dir, "seq.yaml");
    // An unused material changes the set's content hash but no captured byte.
    let set = std::fs::read_to_string(dir.join("set.yaml")).unwrap();
    std::fs::write(
        dir.join("set.yaml"),
        set.replace(
            "materials:\n",
            "materials:\n  unused: { diffuse: [0.1, 0.2, 0.3] }\n",
        ),
    )
    .unwrap();
    let (status, ran) = run(&dir, "seq.yaml");
    assert_eq!(
        ran.get(&TaskKind::CaptureTile),
        Some(&24),
        "the capture reads the set: it reruns"
    );
    assert!(
        !ran.contains_key(&TaskKind::AssembleFace)
            && !ran.contains_key(&TaskKind::MeshFace)
            && !ran.contains_key(&TaskKind::FacadeAsset),
        "{ran:?}"
    );
    // Cut off by content: the assembled faces, the meshes, the asset and the renders
    // through the Facade, which read the asset, not the set; the full-set renders read
    // the set and rerun, but their outputs are byte-identical (no timings in outputs),
    // so the metrics and the report are cut off too.
    let cut_off = plan::plan(&load(&dir, "seq.yaml"))
        .tasks
        .iter()
        .filter(|t| {
            matches!(
                t.key_input.kind,
                TaskKind::AssembleFace
                    | TaskKind::MeshFace
                    | TaskKind::FacadeAsset
                    | TaskKind::ShotMetrics
                    | TaskKind::Report
            ) || (t.key_input.kind == TaskKind::ValidationRender && t.id.ends_with("/facade"))
        })
        .count();
    assert_eq!(status.get("early"), Some(&cut_off), "{status:?}");
}

#[test]
fn a_corrupt_entry_is_detected_and_rebuilt() {
    let dir = sequence_dir("orch_corrupt", &sequence_text(SHOT_A));
    run(&dir, "seq.yaml");
    let seq = load(&dir, "seq.yaml");
    let p = plan::plan(&seq);
    let t = p
        .tasks
        .iter()
        .find(|t| t.key_input.kind == TaskKind::AssembleFace)
        .unwrap();
    let face = dir
        .join(".facade-cache/entries")
        .join(t.key.hex())
        .join("out/face.exr");
    let bytes = std::fs::read(&face).unwrap();
    std::fs::write(&face, &bytes[..bytes.len() / 2]).unwrap();
    let (status, ran) = run(&dir, "seq.yaml");
    assert_eq!(
        ran,
        BTreeMap::from([(TaskKind::AssembleFace, 1)]),
        "only the corrupt entry is rebuilt: {status:?}"
    );
    assert_eq!(
        std::fs::read(&face).unwrap(),
        bytes,
        "the rebuilt entry is byte-identical"
    );
}

/// Runs SHOT_A's sequence in a fresh folder and returns it with the planned task `id`.
fn run_and_pick(name: &str, id: &str) -> (TestDir, plan::Task) {
    let dir = sequence_dir(name, &sequence_text(SHOT_A));
    run(&dir, "seq.yaml");
    let t = plan::plan(&load(&dir, "seq.yaml"))
        .tasks
        .into_iter()
        .find(|t| t.id == id)
        .unwrap_or_else(|| panic!("no task {id}"));
    (dir, t)
}

#[test]
fn a_task_runs_alone_from_its_key() {
    let (dir, t) = run_and_pick("orch_task_run", "validation_render/sh010/10/facade");
    let entry = dir.join(".facade-cache/entries").join(t.key.hex());
    let before = std::fs::read(entry.join("out/image.exr")).unwrap();
    std::fs::remove_dir_all(&entry).unwrap();
    facade_ok(
        &dir,
        &["task", "run", &t.key.hex(), "--cache", ".facade-cache"],
    );
    assert_eq!(
        std::fs::read(entry.join("out/image.exr")).unwrap(),
        before,
        "same inputs, same bytes"
    );
    let o = facade_exits(&dir, &["task", "run", "00", "--cache", ".facade-cache"], 2);
    assert!(o.stderr.contains("KEY"), "{}", o.stderr);
}

/// A garbled task spec in the cache is written again by the next run, even when the task
/// itself is cached, so `task run KEY` works from it afterwards.
#[test]
fn a_run_repairs_a_garbled_spec() {
    let (dir, t) = run_and_pick("orch_spec_repair", "validation_render/sh010/10/facade");
    let spec = dir
        .join(".facade-cache/specs")
        .join(format!("{}.json", t.key.hex()));
    std::fs::write(&spec, b"{ not json").unwrap();
    let garbled = facade_exits(
        &dir,
        &["task", "run", &t.key.hex(), "--cache", ".facade-cache"],
        1,
    );
    assert!(
        garbled.stderr.contains(&format!("{}.json", t.key.hex())),
        "the error names the spec: {}",
        garbled.stderr
    );
    let (status, _) = run(&dir, "seq.yaml");
    assert_eq!(status.get("run"), None, "everything was cached: {status:?}");
    let entry = dir.join(".facade-cache/entries").join(t.key.hex());
    std::fs::remove_dir_all(&entry).unwrap();
    facade_ok(
        &dir,
        &["task", "run", &t.key.hex(), "--cache", ".facade-cache"],
    );
    assert!(entry.join("out/image.exr").is_file());
}

#[test]
fn plan_prints_counts_keys_status_and_why() {
    let dir = sequence_dir("orch_plan", &sequence_text(SHOT_A));
    let plan_out = |fmt: &str| facade_ok(&dir, &["plan", "seq.yaml", "--format", fmt]).stdout;
    let text = plan_out("text");
    assert!(
        text.contains("capture_tile") && text.contains("    24 ") && text.contains("to run"),
        "{text}"
    );
    run(&dir, "seq.yaml");
    let text = std::fs::read_to_string(dir.join("seq.yaml")).unwrap();
    std::fs::write(dir.join("seq.yaml"), text.replace("fov: 50 }", "fov: 55 }")).unwrap();
    let json: serde_json::Value = serde_json::from_str(&plan_out("json")).unwrap();
    let tasks = json["tasks"].as_array().unwrap();
    let render = tasks
        .iter()
        .find(|t| t["id"] == "validation_render/sh010/1/full")
        .unwrap();
    assert_eq!(render["status"], "to run");
    assert!(
        render["why"]
            .as_str()
            .unwrap()
            .contains("parameter `camera`"),
        "{render}"
    );
    assert!(
        tasks
            .iter()
            .filter(|t| t["kind"] == "capture_tile")
            .all(|t| t["status"] == "cached")
    );
    assert!(plan_out("dot").starts_with("digraph"));
}

#[test]
fn shots_from_one_spot_share_an_automatic_facade() {
    let shot = |name: &str, pos: &str| {
        format!(
            "  - name: {name}\n    frames: [1, 3]\n    camera: {{ position: {pos}, look_at: [0, 0, -1], fov: 40 }}\n    validate: {{ resolution_scale: 0.1, spp: 1 }}\n"
        )
    };
    let text = format!(
        "sequence: t\nset: set.yaml\nshots:\n{}{}{}",
        shot("a", "[0, 0, 0.3]"),
        shot("b", "[0, 0, 0.3]"),
        shot("c", "[0.5, 0.2, 0.6]")
    );
    let dir = sequence_dir("orch_reuse", &text);
    let p = plan::plan(&load(&dir, "seq.yaml"));
    assert_eq!(p.facades.len(), 2, "{:?}", p.facades);
    assert_eq!(p.facades[0].shots, ["a", "b"]);
    assert_eq!(p.facades[1].shots, ["c"]);
    assert!(p.facades[0].reasons[1].contains("parallax radius"));
}

#[test]
fn bad_sequences_are_refused_with_their_place() {
    let dir = sequence_dir("orch_bad", "");
    let cases = [
        (
            sequence_text(&format!("{SHOT_A}{SHOT_A}")),
            "duplicate shot name `sh010`",
        ),
        (
            sequence_text(&SHOT_A.replace("frames: [1, 10]", "frames: [10, 1]")),
            "ends (1) before it starts (10)",
        ),
        (
            sequence_text(&SHOT_A.replace("facade: box", "facade: boxx")),
            "no Facade named `boxx`",
        ),
        (
            sequence_text(SHOT_A).replace("sequence: test", "sequence: test\nqualty: final"),
            "unknown field `qualty`",
        ),
        (
            sequence_text(SHOT_A).replace("set: set.yaml", "set: nowhere.yaml"),
            "does not exist",
        ),
        (
            sequence_text(SHOT_A).replace("sequence: test", "sequence: test\nquality: best"),
            "unknown quality preset `best`",
        ),
    ];
    for (text, says) in cases {
        std::fs::write(dir.join("bad.yaml"), &text).unwrap();
        let err = facade_exits(&dir, &["run", "bad.yaml", "--output", "out"], 2).stderr;
        assert!(
            err.contains("bad.yaml:") && err.contains(says),
            "expected `{says}` with a location: {err}"
        );
        assert!(
            !dir.join("out").exists(),
            "nothing is written for bad input"
        );
    }
}

#[test]
fn the_documented_job_files_plan() {
    for f in ["minimal", "shared-facade", "animated-camera"] {
        let p = repo().join(format!("jobs/examples/{f}.yaml"));
        let seq = sequence::load_file(&p, &Overrides::default())
            .unwrap_or_else(|e| panic!("{f}: {}", facade::cli::Error::from(e).report()));
        let plan = plan::plan(&seq);
        assert!(plan.counts()[&TaskKind::CaptureTile] > 0, "{f}");
    }
    let c = facade::sequence::load::config();
    assert!(
        c.presets.contains_key(&c.quality),
        "config/default.yaml's default preset exists"
    );
}

/// kill -9 in the middle of a run loses at most the tasks in flight: the next run resumes
/// from the cache, rebuilds nothing that was finished, and ends with every entry valid.
#[test]
fn a_run_killed_with_sigkill_resumes_from_the_cache() {
    let text = sequence_text(SHOT_A).replace("spp: 2, mesh", "spp: 64, mesh");
    // The kill proves something only if it lands mid-run: with some entries finished, not
    // all, the process still running and no run record written. The timing is the
    // machine's, so a kill that missed is tried again (in a fresh folder), a few times.
    let mut missed = Vec::new();
    let (dir, planned, done_before) = loop {
        let dir = sequence_dir("orch_kill", &text);
        let planned = plan::plan(&load(&dir, "seq.yaml")).tasks.len();
        let cache = dir.join(".facade-cache");
        let mut child = spawn_facade(
            &dir,
            &["run", "seq.yaml", "--workers", "2", "--output", "out"],
        );
        let start = Instant::now();
        while cache_entries(&cache) < 4
            && start.elapsed() < Duration::from_secs(60)
            && child.try_wait().unwrap().is_none()
        {
            std::thread::sleep(Duration::from_millis(5));
        }
        unsafe { libc::kill(child.id() as i32, libc::SIGKILL) };
        let status = child.wait().unwrap();
        let done = cache_entries(&cache);
        let record = dir.join("out/run.json").exists();
        if status.signal() == Some(libc::SIGKILL) && (4..planned).contains(&done) && !record {
            break (dir, planned, done);
        }
        missed.push(format!(
            "{status}, {done} of {planned} entries, run.json written: {record}"
        ));
        assert!(
            missed.len() < 5,
            "the kill never landed mid-run: {missed:#?}"
        );
    };
    let (status, _) = run(&dir, "seq.yaml");
    assert_eq!(
        status.get("cached"),
        Some(&done_before),
        "every finished entry is reused, none rebuilt: {status:?}"
    );
    assert_eq!(
        status.get("run").copied().unwrap_or(0) + status.get("early").copied().unwrap_or(0),
        planned - done_before,
        "the rest runs: {status:?}"
    );
    // Every entry is whole.
    let cache = facade::cache::Cache::open(&dir.join(".facade-cache")).unwrap();
    assert_eq!(cache.entry_keys().len(), planned);
    for k in cache.entry_keys() {
        assert!(
            cache.contains_valid(&k),
            "entry {k} is corrupt after the kill"
        );
    }
    // What the killed run was building is gone from tmp/ (the resumed run swept it).
    let left: Vec<_> = std::fs::read_dir(dir.join(".facade-cache/tmp"))
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert!(left.is_empty(), "left in tmp/: {left:?}");
}

/// `cache gc` keeps what the named sequences need at every quality preset: a `final` run's
/// entries survive a gc that names the sequence (and nothing it needs is rebuilt).
#[test]
fn cache_gc_keeps_the_entries_of_every_quality() {
    // Small production frames: `final` renders every frame (its frames stage) and
    // validates to a tighter budget.
    let text = sequence_text(SHOT_A).replace("shots:\n", "resolution: [48, 36]\nshots:\n");
    let dir = sequence_dir("orch_gc_quality", &text);
    run(&dir, "seq.yaml");
    let final_run = [
        "run",
        "seq.yaml",
        "--quality",
        "final",
        "--output",
        "out-final",
    ];
    facade_ok(&dir, &final_run);
    let before = cache_entries(&dir.join(".facade-cache"));
    let gc = facade_ok(&dir, &["cache", "gc", "seq.yaml"]);
    assert!(gc.stdout.contains("removed 0 entries"), "{}", gc.stdout);
    assert_eq!(cache_entries(&dir.join(".facade-cache")), before);
    let again = facade_ok(&dir, &final_run);
    assert!(again.stderr.contains(" 0 run, "), "{}", again.stderr);
}

#[test]
fn cache_du_and_gc_keep_what_sequences_need() {
    let dir = sequence_dir("orch_gc", &sequence_text(&format!("{SHOT_A}{SHOT_B}")));
    run(&dir, "seq.yaml");
    std::fs::write(dir.join("only-a.yaml"), sequence_text(SHOT_A)).unwrap();
    let before = cache_entries(&dir.join(".facade-cache"));
    let gc = facade_ok(&dir, &["cache", "gc", "only-a.yaml"]);
    let removed = before - cache_entries(&dir.join(".facade-cache"));
    assert!(removed > 0, "gc removed nothing");
    assert!(
        gc.stdout.contains(&format!("removed {removed} entries")),
        "{}",
        gc.stdout
    );
    // sh010 stays cached; sh020's renders and the old report are gone.
    let (status, ran) = run(&dir, "only-a.yaml");
    // (Its metrics and report differ from the two-shot run's: the Facade's cost is no
    // longer shared.)
    assert_eq!(
        ran,
        BTreeMap::from([(TaskKind::ShotMetrics, 1), (TaskKind::Report, 1)]),
        "{status:?}"
    );
    let seq = load(&dir, "seq.yaml");
    let cache = facade::cache::Cache::open(&seq.cache).unwrap();
    let gone = plan::plan(&seq)
        .tasks
        .iter()
        .filter(|t| t.id.starts_with("validation_render/sh020"))
        .all(|t| !cache.entry_dir(&t.key).exists());
    assert!(gone, "gc removes what no named sequence needs");
    let du = facade_ok(&dir, &["cache", "du", "--cache", ".facade-cache"]).stdout;
    let total = du.lines().last().unwrap_or_default();
    assert!(
        total.starts_with("total")
            && total.ends_with(&format!(
                " in {} entries",
                cache_entries(&dir.join(".facade-cache"))
            )),
        "{du}"
    );
}

#[test]
fn a_failing_task_is_retried_then_only_its_dependents_are_skipped() {
    let dir = sequence_dir("orch_failure", &sequence_text(&format!("{SHOT_A}{SHOT_B}")));
    let err = Ran::of(
        facade_command(&dir, &["run", "seq.yaml", "--output", "out"])
            .env("FACADE_INJECT_FAILURE", "validation_render/sh020"),
    )
    .exits(1)
    .stderr;
    assert!(
        err.contains("failed: validation_render/sh020/1/full") && err.contains("injected failure"),
        "{err}"
    );
    let run = run_record(&dir.join("out"));
    let status = |id: &str| task_record(&run, id)["status"].clone();
    assert_eq!(status("validation_render/sh020/1/full"), "failed");
    assert_eq!(
        task_record(&run, "validation_render/sh020/1/full")["attempts"],
        2,
        "one retry (run.retries = 1)"
    );
    assert_eq!(status("shot_metrics/sh020"), "skipped");
    assert_eq!(status("report/test"), "skipped");
    assert_eq!(
        status("shot_metrics/sh010"),
        "run",
        "everything else still runs"
    );
    assert_eq!(
        run["tasks"]["failed"].as_u64(),
        Some(2),
        "both sh020 renders"
    );
}

#[test]
fn sequences_share_a_cache_and_a_run_holds_its_lock() {
    let dir = sequence_dir("orch_shared_cache", &sequence_text(SHOT_A));
    // A second sequence on another set, same cache.
    let other = std::fs::read_to_string(dir.join("set.yaml"))
        .unwrap()
        .replace(
            "emission: [18.387, 13.9873, 6.75357]",
            "emission: [5, 5, 5]",
        );
    std::fs::write(dir.join("other-set.yaml"), other).unwrap();
    std::fs::write(
        dir.join("other.yaml"),
        sequence_text(SHOT_B)
            .replace("set: set.yaml", "set: other-set.yaml")
            .replace("sequence: test", "sequence: other"),
    )
    .unwrap();
    run(&dir, "seq.yaml");
    run(&dir, "other.yaml");
    let set = std::fs::read_to_string(dir.join("set.yaml")).unwrap();
    std::fs::write(
        dir.join("set.yaml"),
        set.replace(
            "emission: [18.387, 13.9873, 6.75357]",
            "emission: [18, 13, 6]",
        ),
    )
    .unwrap();
    let (status, _) = run(&dir, "other.yaml");
    let planned = plan::plan(&load(&dir, "other.yaml")).tasks.len();
    assert_eq!(
        status,
        BTreeMap::from([("cached", planned)]),
        "the other set's shots stay cached"
    );

    let cache = facade::cache::Cache::open(&dir.join(".facade-cache")).unwrap();
    let _held = cache.lock().unwrap();
    let o = facade_exits(&dir, &["run", "seq.yaml", "--output", "out"], 75);
    assert!(
        o.stderr.contains("another facade run is using the cache")
            && !o.stderr.contains("invalid argument"),
        "{}",
        o.stderr
    );
}

#[test]
fn a_capture_point_inside_a_closed_object_is_warned_about() {
    // The Cornell box's large box holds the point (-0.33, -0.6, -0.28).
    let text = sequence_text(SHOT_A).replace("at: [0, 0, 0]", "at: [-0.33, -0.6, -0.28]");
    let dir = sequence_dir("orch_inside", &text);
    let err = facade_ok(&dir, &["plan", "seq.yaml"]).stderr;
    assert!(
        err.contains("warning: the capture point of Facade `box`")
            && err.contains("inside a closed object"),
        "{err}"
    );
    // The box's centre of the room is not.
    std::fs::write(dir.join("ok.yaml"), sequence_text(SHOT_A)).unwrap();
    // (The plan must have been made and printed: a command that failed early would
    // print no warning either.)
    let ok = facade_ok(&dir, &["plan", "ok.yaml"]);
    assert!(ok.stdout.contains("capture_tile"), "{}", ok.stdout);
    assert!(
        !ok.stderr.contains("inside a closed object"),
        "{}",
        ok.stderr
    );
}

#[test]
fn the_report_opens_in_headless_chromium_with_every_image_and_a_row_per_shot() {
    let dir = sequence_dir("orch_report", &sequence_text(&format!("{SHOT_A}{SHOT_B}")));
    run(&dir, "seq.yaml");
    let report = dir.join("out/report");
    let json = read_json(&report.join("report.json"));
    assert!(json["totals"]["savings_percent"].is_number());
    assert_eq!(json["facades"][0]["name"], "box");
    assert!(json["facades"][0]["build_cost_core_s"].as_f64().unwrap() > 0.0);
    for shot in json["shots"].as_array().unwrap() {
        for key in [
            "name",
            "facade",
            "mode",
            "frames",
            "cost_per_frame_full_core_s",
            "cost_per_frame_facade_core_s",
            "projected_cost_full_core_s",
            "projected_cost_facade_core_s",
            "savings_percent",
            "bias_relmse",
            "noise_relmse",
        ] {
            assert!(shot.get(key).is_some(), "report.json shots[] lacks `{key}`");
        }
        assert!(shot["noise_relmse"].as_f64().unwrap() >= 0.0);
    }
    let noisy = json["shots"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|s| s["noise_relmse"].as_f64().unwrap() > 0.0)
        .count();
    assert!(
        noisy >= 1,
        "a 2-spp render has measurable noise (half-sample buffers)"
    );
    assert_eq!(
        std::fs::read_to_string(report.join("report.csv"))
            .unwrap()
            .lines()
            .count(),
        3
    );

    let chromium = std::env::var("CHROMIUM").unwrap_or_else(|_| "/usr/bin/chromium".into());
    assert!(
        std::path::Path::new(&chromium).exists(),
        "headless Chromium is needed ({chromium}); `apt-get install chromium` (.ci/run does)"
    );
    let profile = dir.join("chromium-profile");
    let o = Ran::of(
        std::process::Command::new(&chromium)
            .args([
                "--headless",
                "--no-sandbox",
                "--disable-gpu",
                "--disable-quic",
                "--no-first-run",
                "--disable-background-networking",
                "--disable-component-update",
                "--disable-sync",
                "--virtual-time-budget=10000",
                "--dump-dom",
            ])
            .arg(format!("--user-data-dir={}", profile.display()))
            .arg(format!("file://{}", report.join("index.html").display())),
    )
    .succeeds();
    let dom = o.stdout;
    assert!(
        dom.contains("data-images=\"ok\""),
        "some image did not load: {}",
        &dom[..dom.len().min(400)]
    );
    assert_eq!(
        dom.matches("<tr class=\"shot\">").count(),
        2,
        "one table row per shot"
    );
    assert!(
        dom.matches("<img ").count() >= 9,
        "reference, Facade and heatmap per validated frame"
    );

    // Rebuilt from the cache, without rendering.
    std::fs::remove_dir_all(&report).unwrap();
    facade_ok(&dir, &["report", "out"]);
    assert!(report.join("index.html").is_file() && report.join("img").is_dir());
    let compare = facade_ok(&dir, &["report", "--compare", "out", "out"]).stdout;
    assert!(compare.contains("sh010: cost/frame Facade"), "{compare}");
}

/// `facade report OUTPUT` swaps a rebuilt report in only once it is whole: when the cache
/// can't rebuild it (a metrics entry corrupt, then gone), the command fails and the cached
/// report entry is still there and valid.
#[test]
fn a_report_rebuild_that_fails_keeps_the_cached_report() {
    let dir = sequence_dir("orch_report_keep", &sequence_text(SHOT_A));
    run(&dir, "seq.yaml");
    let seq = load(&dir, "seq.yaml");
    let p = plan::plan(&seq);
    let key_of = |kind| {
        p.tasks
            .iter()
            .find(|t| t.key_input.kind == kind)
            .unwrap()
            .key
    };
    let (report, metrics) = (key_of(TaskKind::Report), key_of(TaskKind::ShotMetrics));
    let cache = facade::cache::Cache::open(&seq.cache).unwrap();
    let rebuild = || Ran::of(&mut facade_command(&dir, &["report", "out"]));
    let metrics_json = cache.output(&metrics, "metrics.json");
    std::fs::write(&metrics_json, b"{}").unwrap();
    let o = rebuild();
    let err = &o.stderr;
    assert!(
        o.code.is_some_and(|c| c != 0) && err.contains("corrupt"),
        "{err}"
    );
    assert!(cache.contains_valid(&report), "the cached report is kept");
    assert!(cache.contains(&metrics), "a failed command moves nothing");
    std::fs::remove_dir_all(cache.entry_dir(&metrics)).unwrap();
    let o = rebuild();
    let err = &o.stderr;
    assert!(
        o.code.is_some_and(|c| c != 0) && err.contains("not in the cache"),
        "{err}"
    );
    assert!(cache.contains_valid(&report), "the cached report is kept");
}

/// Ctrl-C: running tasks finish and are stored, nothing new starts, exit 130; the next
/// run resumes.
#[test]
fn ctrl_c_stops_a_run_cleanly() {
    let text = sequence_text(SHOT_A).replace("spp: 2, mesh", "spp: 64, mesh");
    let dir = sequence_dir("orch_sigint", &text);
    let child = spawn_facade(
        &dir,
        &["run", "seq.yaml", "--workers", "2", "--output", "out"],
    );
    let cache = dir.join(".facade-cache");
    let start = Instant::now();
    while cache_entries(&cache) < 2 && start.elapsed() < Duration::from_secs(60) {
        std::thread::sleep(Duration::from_millis(20));
    }
    unsafe { libc::kill(child.id() as i32, libc::SIGINT) };
    let out = Ran::from_output("facade run".into(), child.wait_with_output().unwrap()).exits(130);
    assert!(out.stderr.contains("interrupted"), "{}", out.stderr);
    let record = run_record(&dir.join("out"));
    assert!(
        record["tasks"]["skipped"].as_u64().unwrap() > 0
            && record["tasks"]["failed"].as_u64() == Some(0),
        "{}",
        record["tasks"]
    );
    let (status, _) = run(&dir, "seq.yaml");
    assert_eq!(status.get("failed"), None);
}
