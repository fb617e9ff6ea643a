//! The Slurm executor on a real two-node cluster (`tests/slurm/cluster.sh`, started by
//! tests/setup.sh): the same results as a local run, tasks on both nodes, and a failing
//! task, a lost node and Ctrl-C survived. One test at a time: they share the cluster.

use crate::common::*;
use crate::farm::{assert_same_entries, planned, sequence_text, shot};
use std::process::Command;
use std::sync::Mutex;
use std::time::{Duration, Instant};

static CLUSTER: Mutex<()> = Mutex::new(());

fn cluster_script() -> std::path::PathBuf {
    repo().join("tests/slurm/cluster.sh")
}

/// Holds the cluster for one test, after checking that both nodes serve. Not up is a
/// failure, not a skip: `bash tests/setup.sh` starts it.
fn cluster() -> std::sync::MutexGuard<'static, ()> {
    let guard = CLUSTER.lock().unwrap_or_else(|p| p.into_inner());
    let out = Command::new("sinfo")
        .args(["-h", "-N", "-o", "%N %t"])
        .output();
    let text = out
        .as_ref()
        .map(|o| String::from_utf8_lossy(&o.stdout).into_owned())
        .unwrap_or_default();
    let idle = |n: &str| {
        text.lines().any(|l| {
            l.starts_with(n) && (l.contains("idle") || l.contains("mix") || l.contains("alloc"))
        })
    };
    assert!(
        out.is_ok() && idle("node1") && idle("node2"),
        "the test Slurm cluster is not up (sinfo: {text:?} {:?}); start it with `bash {} start` (tests/setup.sh does)",
        out.as_ref().err(),
        cluster_script().display()
    );
    guard
}

fn cluster_cmd(args: &[&str]) {
    let st = Command::new("bash")
        .arg(cluster_script())
        .args(args)
        .status()
        .unwrap();
    assert!(st.success(), "cluster.sh {args:?}");
}

/// `squeue` lines `id state node name` of every job (finished ones too).
fn jobs() -> Vec<Vec<String>> {
    let o = Command::new("squeue")
        .args(["--me", "-h", "-t", "all", "-o", "%i %T %N %j"])
        .output()
        .unwrap();
    String::from_utf8_lossy(&o.stdout)
        .lines()
        .map(|l| l.split_whitespace().map(String::from).collect())
        .collect()
}

/// Waits (up to `limit`) for a job whose name holds `name` to be in `state`; its node.
fn wait_for_job(name: &str, state: &str, limit: Duration) -> String {
    let t = Instant::now();
    loop {
        if let Some(j) = jobs()
            .into_iter()
            .find(|j| j.len() >= 4 && j[3].contains(name) && j[1] == state)
        {
            return j[2].clone();
        }
        assert!(t.elapsed() < limit, "no job {name} {state}: {:?}", jobs());
        std::thread::sleep(Duration::from_millis(200));
    }
}

fn hosts(run: &serde_json::Value) -> std::collections::BTreeSet<String> {
    run["records"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|r| r["status"] == "run")
        .filter_map(|r| r["host"].as_str().map(String::from))
        .collect()
}

const SLURM: &[&str] = &["--backend", "slurm"];

#[test]
fn a_sequence_runs_as_slurm_jobs_on_both_nodes_with_the_local_results() {
    let _c = cluster();
    // A second shot whose name would run commands if it reached a shell.
    let evil = shot()
        .replace("name: sh010", "name: \"$(touch pwned); `touch pwned2`\"")
        .replace("frames: [1, 10]", "frames: [1, 1]");
    let dir = sequence_dir("slurm_same", &sequence_text(&evil));
    facade_ok(
        &dir,
        &["run", "seq.yaml", "--output", "local", "--cache", "c-local"],
    );
    let mut args = vec!["run", "seq.yaml", "--output", "slurm", "--cache", "c-slurm"];
    args.extend(SLURM);
    let o = facade_ok(&dir, &args);
    let run = run_record(&dir.join("slurm"));
    assert_eq!(run["tasks"]["failed"], 0, "{}", o.stderr);
    let h = hosts(&run);
    assert!(
        h.contains("node1") && h.contains("node2"),
        "tasks ran on both nodes: {h:?}"
    );
    assert_same_entries(&planned(&dir), &dir.join("c-local"), &dir.join("c-slurm"));
    for p in ["pwned", "pwned2"] {
        assert!(!dir.join(p).exists() && !dir.join("c-slurm/slurm").join(p).exists());
    }
    // Two nodes writing the same key at once leave one whole entry, the same bytes.
    let plan = planned(&dir);
    let t = plan
        .tasks
        .iter()
        .find(|t| t.id == "validation_render/sh010/1/full")
        .unwrap();
    let entry = dir.join("c-slurm/entries").join(t.key.hex());
    let before = std::fs::read(entry.join("out/image.exr")).unwrap();
    std::fs::remove_dir_all(&entry).unwrap();
    let cache = dir.join("c-slurm");
    let ids: Vec<String> = ["node1", "node2"]
        .iter()
        .map(|node| {
            let o = Command::new("sbatch")
                .args([
                    "--parsable",
                    "-o",
                    "/dev/null",
                    &format!("--nodelist={node}"),
                ])
                .arg(format!(
                    "--wrap={} task run {} --cache {}",
                    facade_bin().display(),
                    t.key.hex(),
                    cache.display()
                ))
                .output()
                .unwrap();
            assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
            String::from_utf8_lossy(&o.stdout).trim().to_string()
        })
        .collect();
    for id in &ids {
        let t0 = Instant::now();
        while !jobs().iter().any(|j| &j[0] == id && j[1] == "COMPLETED") {
            assert!(
                t0.elapsed() < Duration::from_secs(60),
                "job {id}: {:?}",
                jobs()
            );
            std::thread::sleep(Duration::from_millis(200));
        }
    }
    assert_eq!(std::fs::read(entry.join("out/image.exr")).unwrap(), before);
    // A run again is all cached (nothing corrupt): nothing submitted.
    let before = jobs().len();
    facade_ok(&dir, &args);
    assert_eq!(run_record(&dir.join("slurm"))["tasks"]["run"], 0);
    assert_eq!(jobs().len(), before, "no job for cached tasks");
}

#[test]
fn a_failing_job_is_resubmitted_then_its_dependents_are_skipped() {
    let _c = cluster();
    let dir = sequence_dir("slurm_fail", &sequence_text(""));
    let failing = "validation_render/sh010/10/facade";
    let mut args = vec!["run", "seq.yaml", "--output", "out"];
    args.extend(SLURM);
    Ran::of(facade_command(&dir, &args).env("FACADE_INJECT_FAILURE", failing)).exits(1);
    let run = run_record(&dir.join("out"));
    let r = task_record(&run, failing);
    assert_eq!(r["status"], "failed");
    assert_eq!(r["attempts"], 2, "resubmitted once (run.retries)");
    assert!(
        r["error"].as_str().unwrap().contains("injected failure"),
        "the task's own error, from its status file: {r}"
    );
    assert_eq!(task_record(&run, "shot_metrics/sh010")["status"], "skipped");
    assert_eq!(task_record(&run, "report/farm")["status"], "skipped");
    assert_eq!(run["tasks"]["failed"], 1);
    // Nothing was left pending in the queue.
    let left: Vec<_> = jobs()
        .into_iter()
        .filter(|j| j[1] == "PENDING" || j[1] == "RUNNING")
        .collect();
    assert!(left.is_empty(), "{left:?}");
}

#[test]
fn a_lost_node_is_survived_with_the_same_results() {
    let _c = cluster();
    let dir = sequence_dir("slurm_node_loss", &sequence_text(""));
    facade_ok(
        &dir,
        &["run", "seq.yaml", "--output", "local", "--cache", "c-local"],
    );
    let plan = planned(&dir);
    // One slow task: its job is running when its node dies.
    let slow = plan
        .tasks
        .iter()
        .find(|t| t.id == "facade_asset/box")
        .unwrap();
    let mut args = vec!["run", "seq.yaml", "--output", "slurm", "--cache", "c-slurm"];
    args.extend(SLURM);
    let child = facade_command(&dir, &args)
        .env("FACADE_INJECT_SLEEP", "facade_asset/box=12")
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let node = wait_for_job(&slow.key.hex()[..12], "RUNNING", Duration::from_secs(120));
    cluster_cmd(&["kill-node", &node, "--all"]);
    wait_for_job(&slow.key.hex()[..12], "NODE_FAIL", Duration::from_secs(90));
    cluster_cmd(&["start-node", &node]);
    let out = Ran::from_output("facade run".into(), child.wait_with_output().unwrap()).succeeds();
    let run = run_record(&dir.join("slurm"));
    let r = task_record(&run, "facade_asset/box");
    assert_eq!(
        r["attempts"], 2,
        "resubmitted after the node failed: {}",
        out.stderr
    );
    assert_eq!(run["tasks"]["failed"], 0);
    assert_same_entries(&plan, &dir.join("c-local"), &dir.join("c-slurm"));
}

#[test]
fn ctrl_c_cancels_the_runs_jobs_and_leaves_the_cache_valid() {
    let _c = cluster();
    let dir = sequence_dir("slurm_sigint", &sequence_text(""));
    let mut args = vec!["run", "seq.yaml", "--output", "out"];
    args.extend(SLURM);
    let child = facade_command(&dir, &args)
        .env("FACADE_INJECT_SLEEP", "capture_tile=30")
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    wait_for_job("capture_tile", "RUNNING", Duration::from_secs(60));
    // SAFETY: signalling the child this test started.
    unsafe { libc::kill(child.id() as i32, libc::SIGINT) };
    let t = Instant::now();
    let out = Ran::from_output("facade run".into(), child.wait_with_output().unwrap()).exits(130);
    assert!(
        t.elapsed() < Duration::from_secs(20),
        "stopped promptly: {}",
        out.stderr
    );
    let record = run_record(&dir.join("out"));
    assert_eq!(record["tasks"]["failed"], 0, "{}", record["tasks"]);
    std::thread::sleep(Duration::from_secs(2));
    let left: Vec<_> = jobs()
        .into_iter()
        .filter(|j| j[1] == "PENDING" || j[1] == "RUNNING")
        .collect();
    assert!(left.is_empty(), "the run's jobs were cancelled: {left:?}");
    // The cache is valid: a run resumes and completes.
    let o = facade_ok(&dir, &args);
    assert_eq!(
        run_record(&dir.join("out"))["tasks"]["failed"],
        0,
        "{}",
        o.stderr
    );
    assert!(!o.stderr.contains("corrupt"), "{}", o.stderr);
}
