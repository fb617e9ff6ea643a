//! `facade export openjd`: the template passes the reference `openjd check`, and `openjd
//! run` (openjd-cli, installed by tests/setup.sh) of it fills the cache with a local run's
//! entries, on a small sequence and on the demo.

use crate::common::*;
use crate::farm::{assert_same_entries, sequence_text};
use facade::plan;
use facade::sequence::{self, Overrides};
use std::path::Path;
use std::process::Command;

fn openjd(dir: &Path, args: &[&str]) -> Ran {
    Ran::of(Command::new("openjd").args(args).current_dir(dir))
}

/// Exports `seq` (None: the demo) in `dir`, checks and runs the template, and returns the
/// template's text.
fn export_check_run(dir: &Path, seq: Option<&str>) -> String {
    let mut args = vec!["export", "openjd"];
    args.extend(seq);
    args.extend(["--out", "job.yaml"]);
    let o = facade_ok(dir, &args);
    assert!(o.stderr.contains("wrote job.yaml"), "{}", o.stderr);
    let check = openjd(dir, &["check", "job.yaml"]);
    assert_eq!(
        check.code,
        Some(0),
        "openjd check: {}{}",
        check.stdout,
        check.stderr
    );
    let facade = format!("Facade={}", facade_bin().display());
    let run = openjd(dir, &["run", "job.yaml", "-p", &facade]);
    assert_eq!(
        run.code,
        Some(0),
        "openjd run: {}{}",
        run.stdout,
        run.stderr
    );
    std::fs::read_to_string(dir.join("job.yaml")).unwrap()
}

#[test]
fn an_exported_job_runs_under_openjd_to_the_local_runs_cache() {
    let dir = sequence_dir("openjd_small", &sequence_text(""));
    facade_ok(
        &dir,
        &["run", "seq.yaml", "--output", "local", "--cache", "c-local"],
    );
    let text = export_check_run(&dir, Some("seq.yaml"));
    assert!(
        text.contains("specificationVersion: jobtemplate-2023-09")
            && text.contains("dependsOn: capture_tile")
            && text.contains("default: .facade-cache"),
        "{text}"
    );
    let seq = sequence::load_file(&dir.join("seq.yaml"), &Overrides::default()).unwrap();
    assert_same_entries(
        &plan::plan(&seq),
        &dir.join("c-local"),
        &dir.join(".facade-cache"),
    );
    // The publish step wrote the outputs folder from the cache.
    assert!(dir.join("facade-out/report/report.json").is_file());
    // Exported again, everything is cached: only the publish step is left.
    facade_ok(
        &dir,
        &["export", "openjd", "seq.yaml", "--out", "again.yaml"],
    );
    let again = std::fs::read_to_string(dir.join("again.yaml")).unwrap();
    assert!(
        !again.contains("capture_tile") && again.contains("publish"),
        "{again}"
    );
}

#[test]
fn the_demo_runs_under_openjd_to_the_local_runs_cache() {
    let dir = temp_dir("openjd_demo");
    export_check_run(&dir, None);
    let seq_path = dir.join("facade-out/demo-sequence/sequence.yaml");
    facade_ok(
        &dir,
        &[
            "run",
            &seq_path.to_string_lossy(),
            "--output",
            "local",
            "--cache",
            "c-local",
        ],
    );
    let seq = sequence::load_file(&seq_path, &Overrides::default()).unwrap();
    assert_same_entries(
        &plan::plan(&seq),
        &dir.join("c-local"),
        &dir.join("facade-out/demo-sequence/.facade-cache"),
    );
}
