//! What each executor costs: makespan of one sequence from an empty cache under `local`
//! (2 workers), `process` (2 children), `slurm` (one task a job) and `slurm` with 8 tasks
//! a job, in alternating rounds; the overhead per task (slot-seconds: makespan x 2 slots
//! / tasks, minus the mean of the tasks' own wall time); the latency of a task (from
//! submission to the dispatcher seeing its end, minus its own time: queueing included);
//! and the rate of `sbatch` submissions.
//!
//! ```sh
//! cargo build --release && bash tests/slurm/cluster.sh start
//! cargo run --release --example bench_farm -- [--rounds 3] [--demo] [--no-slurm]
//! ```
//! Without `--demo` the sequence is a small one on the Cornell box (43 tiny tasks: the
//! overhead dominates); with it, the embedded demo (401 tasks).

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

const SMALL: &str = r#"sequence: bench
set: set.yaml
facades:
  - { name: box, at: [0, 0, 0], resolution: 16, tiles: 2, spp: 2, mesh: "adaptive:0.01" }
shots:
  - name: sh010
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
    validate: { frames: [first, last], resolution_scale: 0.1, spp: 2, max_spp: 8 }
"#;

fn facade() -> PathBuf {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("target/release/facade");
    assert!(p.is_file(), "build it first: cargo build --release");
    p
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    if v.is_empty() {
        return f64::NAN;
    }
    v[v.len() / 2]
}

/// One backend's figures over the rounds.
#[derive(Default)]
struct Figures {
    makespans: Vec<f64>,
    /// Slot-seconds of overhead per task.
    overheads: Vec<f64>,
    /// Median latency beyond the task's own time.
    latencies: Vec<f64>,
    tasks: usize,
}

struct Backend {
    name: &'static str,
    args: &'static [&'static str],
    /// Appended to the sequence file.
    run_block: &'static str,
}

/// One run from an empty cache: makespan, per-task latencies beyond the task's own time,
/// the tasks' own mean wall time, and how many ran.
fn run_once(dir: &Path, seq_text: &str, b: &Backend) -> (f64, Vec<f64>, f64, usize) {
    let cache = dir.join("cache");
    let _ = std::fs::remove_dir_all(&cache);
    let _ = std::fs::remove_dir_all(dir.join("out"));
    std::fs::write(dir.join("seq.yaml"), format!("{seq_text}{}", b.run_block)).unwrap();
    let t = Instant::now();
    let o = Command::new(facade())
        .args(["run", "seq.yaml", "--output", "out", "--cache", "cache"])
        .args(b.args)
        .current_dir(dir)
        .output()
        .unwrap();
    let wall = t.elapsed().as_secs_f64();
    assert!(
        o.status.success(),
        "{}: {}",
        b.name,
        String::from_utf8_lossy(&o.stderr)
    );
    let run: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.join("out/run.json")).unwrap()).unwrap();
    let mut overheads = Vec::new();
    let mut own = 0.0;
    let mut ran = 0;
    for r in run["records"].as_array().unwrap() {
        if r["status"] != "run" {
            continue;
        }
        ran += 1;
        let key = r["key"].as_str().unwrap();
        let m: serde_json::Value = serde_json::from_slice(
            &std::fs::read(cache.join("entries").join(key).join("manifest.json")).unwrap(),
        )
        .unwrap();
        let task_wall = m["wall_seconds"].as_f64().unwrap();
        own += task_wall;
        overheads.push(r["wall_seconds"].as_f64().unwrap() - task_wall);
    }
    (wall, overheads, own / ran.max(1) as f64, ran)
}

fn sbatch_rate(dir: &Path, n: usize) -> Option<f64> {
    let mut times = Vec::new();
    for _ in 0..n {
        let t = Instant::now();
        let o = Command::new("sbatch")
            .args([
                "--parsable",
                "--no-requeue",
                "-o",
                "/dev/null",
                "--wrap",
                "true",
            ])
            .current_dir(dir)
            .output()
            .ok()?;
        if !o.status.success() {
            return None;
        }
        times.push(t.elapsed().as_secs_f64());
    }
    Some(median(times))
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let rounds: usize = args
        .iter()
        .position(|a| a == "--rounds")
        .and_then(|i| args.get(i + 1)?.parse().ok())
        .unwrap_or(3);
    let demo = args.iter().any(|a| a == "--demo");
    let slurm = !args.iter().any(|a| a == "--no-slurm");
    let dir = std::env::temp_dir().join(format!("facade-bench-farm-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let seq_text = if demo {
        let d = dir.join("demo");
        let o = Command::new(facade())
            .args(["plan", "--output"])
            .arg(&d)
            .output()
            .unwrap();
        assert!(o.status.success());
        let s = std::fs::read_to_string(d.join("demo-sequence/sequence.yaml")).unwrap();
        std::fs::copy(d.join("demo-sequence/street.yaml"), dir.join("street.yaml")).unwrap();
        s
    } else {
        std::fs::copy(
            PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("examples/cornell-box/scene.yaml"),
            dir.join("set.yaml"),
        )
        .unwrap();
        SMALL.to_string()
    };
    let mut backends = vec![
        Backend {
            name: "local",
            args: &["--backend", "local", "--workers", "2"],
            run_block: "",
        },
        Backend {
            name: "process",
            args: &["--backend", "process", "--workers", "2"],
            run_block: "",
        },
    ];
    if slurm {
        backends.push(Backend {
            name: "slurm",
            args: &["--backend", "slurm"],
            run_block: "",
        });
        backends.push(Backend {
            name: "slurm-8-per-job",
            args: &["--backend", "slurm"],
            run_block: "run:\n  slurm: { tasks_per_job: 8 }\n",
        });
    }
    let mut results: Vec<Figures> = backends.iter().map(|_| Figures::default()).collect();
    for round in 0..rounds {
        // Alternating: every round runs each backend once, in turn.
        for (b, r) in backends.iter().zip(results.iter_mut()) {
            let (wall, latencies, own, ran) = run_once(&dir, &seq_text, b);
            eprintln!("round {round} {}: {wall:.2} s, {ran} tasks", b.name);
            r.makespans.push(wall);
            r.overheads.push(wall * 2.0 / ran as f64 - own);
            r.latencies.push(median(latencies));
            r.tasks = ran;
        }
    }
    println!(
        "sequence: {}",
        if demo {
            "demo (night street)"
        } else {
            "small (Cornell box)"
        }
    );
    println!("backend           tasks  makespan_s  overhead_slot_s_per_task  latency_s");
    for (b, r) in backends.iter().zip(&results) {
        println!(
            "{:16} {:6}  {:10.2}  {:24.3}  {:9.3}",
            b.name,
            r.tasks,
            median(r.makespans.clone()),
            median(r.overheads.clone()),
            median(r.latencies.clone())
        );
    }
    println!("(medians over rounds; 2 slots: 2 workers, or the 2 one-CPU nodes)");
    if slurm && let Some(s) = sbatch_rate(&dir, 30) {
        println!(
            "sbatch: {:.1} ms per submission (median of 30), {:.0} jobs/s",
            s * 1e3,
            1.0 / s
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}
