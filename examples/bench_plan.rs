//! Orchestrator benchmark: prints medians.
//!
//!     cargo run --release --example bench_plan
//!
//! 1. Planning and hashing a synthetic 1000-shot sequence (50k+ tasks).
//! 2. A no-op rerun of the embedded demo (after one full run) and the scheduler's
//!    overhead per cached task.

use facade::commands::{demo, run};
use facade::exec::runner::Silent;
use facade::sequence::{self, Overrides};
use std::time::Instant;

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(|a, b| a.partial_cmp(b).unwrap());
    v[v.len() / 2]
}

fn main() {
    let dir = std::path::PathBuf::from("target/bench-plan");
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("set.yaml"), include_str!("cornell-box/scene.yaml")).unwrap();
    let mut y = String::from("sequence: synthetic\nset: set.yaml\nfacades:\n");
    for f in 0..400 {
        y += &format!(
            "  - {{ name: f{f}, at: [{}, 0, 0], resolution: 64, tiles: 4 }}\n",
            f as f64 * 1e-3
        );
    }
    y += "shots:\n";
    for s in 0..1000 {
        y += &format!(
            "  - name: sh{s:04}\n    frames: [1, 48]\n    camera:\n      keys:\n        - {{ frame: 1, position: [0, 0, {z}], look_at: [0, 0, -1], fov: 40 }}\n        - {{ frame: 48, position: [0.01, 0, {z}], look_at: [0, 0, -1], fov: 40 }}\n    foreground:\n      materials: {{ m: {{ diffuse: [0.5, 0.5, 0.5] }} }}\n      objects: [{{ shape: sphere, subdivisions: 1, material: m, transform: {{ scale: 0.1, translate: [0, 0, {fz}] }} }}]\n    facade: f{f}\n    validate: {{ frames: [first, middle, last] }}\n",
            z = 0.5 + s as f64 * 1e-4,
            fz = -0.2 - s as f64 * 1e-4,
            f = s % 400
        );
    }
    std::fs::write(dir.join("synthetic.yaml"), &y).unwrap();
    let t = Instant::now();
    let seq = sequence::load_file(&dir.join("synthetic.yaml"), &Overrides::default()).unwrap();
    let load = t.elapsed().as_secs_f64();
    let mut times = Vec::new();
    let mut n = 0;
    for _ in 0..5 {
        let t = Instant::now();
        let plan = facade::plan::plan(&seq);
        times.push(t.elapsed().as_secs_f64());
        n = plan.tasks.len();
    }
    println!("synthetic sequence: 1000 shots, 400 Facades, {n} tasks");
    println!(
        "  load + check the YAML {load:.3} s; plan + hash: median {:.3} s of 5",
        median(times)
    );

    let out = std::path::PathBuf::from("target/bench-plan/demo-out");
    let path = demo::materialise_demo(&out.join("demo-sequence")).unwrap();
    let seq = sequence::load_file(
        &path,
        &Overrides {
            output: Some(out.clone()),
            ..Default::default()
        },
    )
    .unwrap();
    let t = Instant::now();
    let first = run::run_sequence(&seq, &facade::plan::plan(&seq), &mut Silent).unwrap();
    let ran = first
        .summary
        .records
        .iter()
        .filter(|r| r.status == facade::exec::runner::Status::Run)
        .count();
    println!(
        "demo: first run {:.1} s ({ran} tasks ran)",
        t.elapsed().as_secs_f64()
    );
    let (mut noop, mut loads, mut sched) = (Vec::new(), Vec::new(), Vec::new());
    let mut tasks = 0;
    for _ in 0..5 {
        let t = Instant::now();
        let seq = sequence::load_file(
            &path,
            &Overrides {
                output: Some(out.clone()),
                ..Default::default()
            },
        )
        .unwrap();
        loads.push(t.elapsed().as_secs_f64());
        let r = run::run_sequence(&seq, &facade::plan::plan(&seq), &mut Silent).unwrap();
        noop.push(t.elapsed().as_secs_f64());
        sched.push(r.summary.wall_seconds);
        tasks = r.summary.records.len();
        assert!(
            r.summary
                .records
                .iter()
                .all(|r| r.status == facade::exec::runner::Status::Cached)
        );
    }
    let m = median(noop);
    println!(
        "  no-op rerun: median {m:.3} s of 5 (loading the sequence and its 1.3M-triangle set {:.3} s)",
        median(loads)
    );
    let s = median(sched);
    println!(
        "  scheduler on {tasks} cached tasks (key lookup, re-hashing every output against its manifest): {s:.3} s, {:.3} ms per task",
        s * 1e3 / tasks as f64
    );
}
