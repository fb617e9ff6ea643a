//! Measurement (issue 11) through the CLI: a sweep builds shared work once and a new point
//! runs alone; report.json's sweep rows and their Pareto front; per-shot verdicts, costs
//! and convergence; verdicts that differ; the extremes of the trade.
//!
//! Every sequence is the Cornell box lit for a diffuse sphere at the box's centre (where
//! the Facade is captured, so a decent Facade is within budget), with one-tile faces of 8
//! or 16 pixels and 40-pixel-wide validation images: seconds in release.

use crate::common::*;
use serde_json::Value;
use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;
use std::time::Instant;

/// A sphere of radius 0.2 at the capture point, seen from 0.9 away.
const FOREGROUND: &str = "    camera: { position: [0, 0, 0.9], look_at: [0, 0, 0], fov: 40 }
    foreground:
      materials: { grey: { diffuse: [0.8, 0.8, 0.8] } }
      objects: [{ shape: sphere, subdivisions: 4, material: grey, transform: { scale: 0.2 } }]
    mode: lighting
";

/// The coarsest Facade: 8-pixel faces, one tile, two triangles per face.
const COARSE: &str = "  - { name: box, at: [0, 0, 0], resolution: 8, tiles: 1, spp: 4, mesh: \"uniform:1\", discontinuity: cut }\n";

/// A static shot of the sphere served by `facade`, with `validate` as written.
fn shot(name: &str, facade: &str, validate: &str) -> String {
    format!(
        "  - name: {name}\n    frames: [1, 10]\n{FOREGROUND}    facade: {facade}\n    validate: {{ frames: [first], resolution_scale: 0.25, {validate} }}\n"
    )
}

/// A sequence at production 160x120, 32 spp.
fn sequence(facades: &str, shots: &str, rest: &str) -> String {
    format!(
        "sequence: measure\nset: set.yaml\nresolution: [160, 120]\nspp: 32\nfacades:\n{facades}shots:\n{shots}{rest}"
    )
}

const VALIDATE: &str = "spp: 8, max_spp: 4096, error_budget: 0.05";

/// `facade run FILE` in `dir` (output `out/`, cache `cache/`): its run.json.
#[track_caller]
fn run(dir: &Path, file: &str) -> Value {
    facade_ok(dir, &["run", file, "--output", "out", "--cache", "cache"]);
    let r = run_record(&dir.join("out"));
    assert_eq!(r["tasks"]["failed"], 0, "{r:#}");
    r
}

/// `facade plan FILE --format json` against `dir/cache`.
#[track_caller]
fn plan(dir: &Path, file: &str) -> Value {
    let out = facade_ok(dir, &["plan", file, "--format", "json", "--cache", "cache"]);
    serde_json::from_str(&out.stdout).unwrap_or_else(|e| panic!("{e}: {}", out.stdout))
}

fn counts(plan: &Value) -> BTreeMap<String, u64> {
    plan["counts"]
        .as_object()
        .expect("plan has counts")
        .iter()
        .map(|(k, v)| (k.clone(), v.as_u64().unwrap()))
        .collect()
}

fn report(dir: &Path) -> Value {
    read_json(&dir.join("out/report/report.json"))
}

/// A finite number at `v`, named `what` in the failure.
#[track_caller]
fn num(v: &Value, what: &str) -> f64 {
    let x = v
        .as_f64()
        .unwrap_or_else(|| panic!("{what} is not a number: {v}"));
    assert!(x.is_finite(), "{what} = {x}");
    x
}

/// [lo, hi] with 0 <= lo <= hi, both finite.
#[track_caller]
fn interval(v: &Value, what: &str) -> [f64; 2] {
    let a = v
        .as_array()
        .unwrap_or_else(|| panic!("{what} is not [lo, hi]: {v}"));
    assert_eq!(a.len(), 2, "{what}: {v}");
    let (lo, hi) = (num(&a[0], what), num(&a[1], what));
    assert!(0.0 <= lo && lo <= hi, "{what} = [{lo}, {hi}]");
    [lo, hi]
}

fn shot_named<'a>(report: &'a Value, name: &str) -> &'a Value {
    report["shots"]
        .as_array()
        .unwrap()
        .iter()
        .find(|s| s["name"] == name)
        .unwrap_or_else(|| panic!("report.json has no shot `{name}`"))
}

/// Check 1: Sweep points share the tasks whose keys agree: a mesh x discontinuity sweep
/// captures once (the same capture tiles as without the sweep), the point equal to the
/// Facade's own settings is the Facade itself, and a third mesh value reruns only its
/// points' meshes, assets, Facade renders and metrics, and the report.
#[test]
fn a_sweep_shares_its_capture_and_a_new_point_runs_only_its_own_tasks() {
    let t = Instant::now();
    let shots = shot("sh010", "box", VALIDATE);
    let sweep = |meshes: &str| {
        format!("sweep:\n  axes:\n    mesh: [{meshes}]\n    discontinuity: [keep, cut]\n")
    };
    let dir = sequence_dir("measure_sweep_shares", &sequence(COARSE, &shots, ""));
    let without = counts(&plan(&dir, "seq.yaml"));
    assert_eq!(without["capture_tile"], 6, "{without:?}");
    std::fs::write(
        dir.join("seq.yaml"),
        sequence(COARSE, &shots, &sweep("uniform:1, uniform:2")),
    )
    .unwrap();
    let with = counts(&plan(&dir, "seq.yaml"));
    // (uniform:1, cut) is the Facade's own settings: 4 distinct Facades in all.
    let expected = BTreeMap::from([
        ("capture_tile", without["capture_tile"]),
        ("assemble_face", 6),
        ("mesh_face", 4 * 6),
        ("facade_asset", 4),
        ("validation_render", 1 + 4),
        ("shot_metrics", 1 + 4),
        ("report", 1),
    ]);
    assert_eq!(
        with,
        expected
            .iter()
            .map(|(k, v)| (k.to_string(), *v))
            .collect::<BTreeMap<_, _>>()
    );
    let first = run(&dir, "seq.yaml");
    assert_eq!(first["by_kind"]["capture_tile"]["planned"], 6, "{first:#}");
    assert_eq!(first["by_kind"]["capture_tile"]["run"], 6, "{first:#}");
    assert_eq!(first["tasks"]["run"], first["tasks"]["planned"]);
    assert_eq!(report(&dir)["sweep"].as_array().unwrap().len(), 4);

    // A third mesh value: two new points (keep and cut).
    std::fs::write(
        dir.join("seq.yaml"),
        sequence(COARSE, &shots, &sweep("uniform:1, uniform:2, uniform:4")),
    )
    .unwrap();
    let p = plan(&dir, "seq.yaml");
    let to_run: BTreeSet<String> = p["tasks"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|t| t["status"] == "to run")
        .map(|t| t["id"].as_str().unwrap().to_string())
        .collect();
    let second = run(&dir, "seq.yaml");
    let mut ran: BTreeMap<String, u64> = BTreeMap::new();
    let mut ran_ids = BTreeSet::new();
    for r in second["records"].as_array().unwrap() {
        let id = r["id"].as_str().unwrap();
        match r["status"].as_str().unwrap() {
            "run" => {
                *ran.entry(r["kind"].as_str().unwrap().to_string())
                    .or_default() += 1;
                ran_ids.insert(id.to_string());
                assert!(
                    id.starts_with("report/") || id.contains("mesh=uniform:4"),
                    "{id} ran, but belongs to no new point"
                );
            }
            "cached" => {}
            s => panic!("{id}: {s}"),
        }
    }
    assert_eq!(
        ran,
        BTreeMap::from([
            ("mesh_face".to_string(), 2 * 6),
            ("facade_asset".to_string(), 2),
            ("validation_render".to_string(), 2),
            ("shot_metrics".to_string(), 2),
            ("report".to_string(), 1),
        ])
    );
    assert_eq!(ran_ids, to_run, "the plan said what would run");
    assert_eq!(second["by_kind"]["capture_tile"]["cached"], 6);
    assert_eq!(second["by_kind"]["assemble_face"]["cached"], 6);
    assert_eq!(report(&dir)["sweep"].as_array().unwrap().len(), 6);
    eprintln!("sweep sharing: {:.1} s", t.elapsed().as_secs_f64());
}

/// Check 2: report.json's `sweep`: a row per (point, render spp) of the swept shot only, with
/// every field; the Pareto flags are the non-dominated points (recomputed here); costs
/// grow and errors fall with the render spp; sweep.csv has the same rows.
#[test]
fn sweep_rows_cover_every_point_and_mark_the_pareto_front() {
    let t = Instant::now();
    let facades = format!(
        "{COARSE}  - {{ name: other, at: [0, 0, 0.1], resolution: 8, tiles: 1, spp: 4, mesh: \"uniform:2\" }}\n"
    );
    let shots = format!(
        "{}{}",
        shot("sh010", "box", VALIDATE),
        shot("sh020", "other", VALIDATE)
    );
    let sweep = "sweep:\n  shots: [sh010]\n  axes:\n    resolution: [8, 16]\n    mesh: [uniform:1, uniform:4]\n    render_spp: [4, 64, 1024]\n";
    let dir = sequence_dir("measure_sweep_rows", &sequence(&facades, &shots, sweep));
    run(&dir, "seq.yaml");
    let r = report(&dir);
    let rows = r["sweep"].as_array().expect("report.json has `sweep`");
    assert_eq!(rows.len(), 2 * 2 * 3, "{rows:#?}");
    let mut seen = BTreeSet::new();
    struct Row {
        point: (u64, String),
        spp: u64,
        cost: f64,
        error: f64,
        pareto: bool,
    }
    let mut parsed = Vec::new();
    for row in rows {
        for field in [
            "shot",
            "facade",
            "settings",
            "render_spp",
            "cost_core_s",
            "bias_relmse_ci95",
            "error_relmse_hi",
            "verdict",
            "pareto",
        ] {
            assert!(
                row.get(field).is_some(),
                "a sweep row without `{field}`: {row}"
            );
        }
        assert_eq!(row["shot"], "sh010", "only the swept shot has rows");
        assert_eq!(row["facade"], "box");
        let s = &row["settings"];
        assert_eq!(s["capture"]["spp"], 4, "an unswept setting is the Facade's");
        assert_eq!(s["mesh"]["discontinuity"], "cut");
        let point = (
            s["capture"]["resolution"].as_u64().unwrap(),
            s["mesh"]["mode"].as_str().unwrap().to_string(),
        );
        let spp = row["render_spp"].as_u64().unwrap();
        assert!(seen.insert((point.clone(), spp)), "duplicate row {row}");
        let [_, hi] = interval(&row["bias_relmse_ci95"], "bias_relmse_ci95");
        let error = num(&row["error_relmse_hi"], "error_relmse_hi");
        assert!(error >= hi, "error {error} below the bias's upper end {hi}");
        let cost = num(&row["cost_core_s"], "cost_core_s");
        assert!(cost > 0.0);
        assert!(
            ["within", "over", "inconclusive"].contains(&row["verdict"].as_str().unwrap()),
            "{row}"
        );
        parsed.push(Row {
            point,
            spp,
            cost,
            error,
            pareto: row["pareto"].as_bool().expect("pareto is a bool"),
        });
    }
    let expected: BTreeSet<_> = [8u64, 16]
        .iter()
        .flat_map(|&res| {
            ["uniform:1", "uniform:4"]
                .iter()
                .flat_map(move |m| [4u64, 64, 1024].map(|spp| ((res, m.to_string()), spp)))
        })
        .collect();
    assert_eq!(seen, expected);
    // Per point: more render spp, more cost and less noise on top of the same bias.
    for a in &parsed {
        for b in parsed
            .iter()
            .filter(|b| b.point == a.point && b.spp > a.spp)
        {
            assert!(b.cost > a.cost, "{:?}: cost falls with render spp", a.point);
            assert!(
                b.error < a.error,
                "{:?}: error grows with render spp",
                a.point
            );
        }
    }
    // The front, from the figures alone: a point is on it unless another is at most as
    // costly and as wrong, and strictly better in one.
    for a in &parsed {
        let dominated = parsed.iter().any(|b| {
            b.cost <= a.cost && b.error <= a.error && (b.cost < a.cost || b.error < a.error)
        });
        assert_eq!(
            a.pareto, !dominated,
            "{:?} at {} spp (cost {}, error {})",
            a.point, a.spp, a.cost, a.error
        );
    }
    let mut front: Vec<&Row> = parsed.iter().filter(|r| r.pareto).collect();
    assert!(!front.is_empty(), "no point on the Pareto front");
    front.sort_by(|a, b| a.cost.total_cmp(&b.cost));
    for w in front.windows(2) {
        assert!(w[1].error <= w[0].error, "the front trades cost for error");
    }

    let csv = std::fs::read_to_string(dir.join("out/report/sweep.csv")).unwrap();
    let mut lines = csv.lines();
    let header: Vec<&str> = lines
        .next()
        .expect("sweep.csv has a header")
        .split(',')
        .collect();
    assert_eq!(
        header,
        "shot,facade,resolution,capture_spp,mesh,discontinuity,render_spp,cost_core_s,bias_relmse_ci95_lo,bias_relmse_ci95_hi,error_relmse_hi,verdict,pareto"
            .split(',')
            .collect::<Vec<_>>()
    );
    let body: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    assert_eq!(body.len(), rows.len(), "{csv}");
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap();
    for (line, row) in body.iter().zip(rows) {
        assert_eq!(line.len(), header.len(), "{line:?}");
        assert_eq!(line[col("shot")], row["shot"].as_str().unwrap());
        assert_eq!(
            line[col("mesh")],
            row["settings"]["mesh"]["mode"].as_str().unwrap()
        );
        assert_eq!(line[col("render_spp")], row["render_spp"].to_string());
        assert_eq!(line[col("pareto")], row["pareto"].to_string());
        assert_eq!(line[col("verdict")], row["verdict"].as_str().unwrap());
        let cost: f64 = line[col("cost_core_s")].parse().unwrap();
        assert_eq!(cost, row["cost_core_s"].as_f64().unwrap());
    }
    eprintln!("sweep rows: {:.1} s", t.elapsed().as_secs_f64());
}

/// Check 3: Per shot: a verdict with its reason, the bias interval, production settings as the
/// sequence says, a positive cost, a speedup or why there is none; every validated frame
/// converged within [validate.spp, validate.max_spp] for both renders.
#[test]
fn every_shot_has_a_verdict_an_interval_production_costs_and_bounded_convergence() {
    let t = Instant::now();
    let moving = "  - name: sh010
    frames: [1, 10]
    camera:
      keys:
        - { frame: 1, position: [0, 0, 0.9], look_at: [0, 0, 0], fov: 40 }
        - { frame: 10, position: [0.05, 0, 0.9], look_at: [0, 0, 0], fov: 40 }
    foreground:
      materials: { grey: { diffuse: [0.8, 0.8, 0.8] } }
      objects: [{ shape: sphere, subdivisions: 4, material: grey, transform: { scale: 0.2 } }]
    mode: lighting
    facade: box
    validate: { frames: [first, last], resolution_scale: 0.25, spp: 8, max_spp: 2048, error_budget: 0.05 }
";
    let fine = "  - { name: fine, at: [0, 0, 0], resolution: 16, tiles: 1, spp: 16, mesh: \"uniform:4\" }\n";
    let shots = format!(
        "{moving}{}",
        shot("sh020", "fine", "spp: 6, max_spp: 1024, error_budget: 0.02")
    );
    let text = sequence(&format!("{COARSE}{fine}"), &shots, "").replace(
        "resolution: [160, 120]\nspp: 32",
        "resolution: [160, 120]\nspp: 48",
    );
    let dir = sequence_dir("measure_shot_figures", &text);
    run(&dir, "seq.yaml");
    let r = report(&dir);
    // (first spp, max spp, validated frames) as the sequence asks.
    let want: [(&str, u32, u32, &[i64]); 2] =
        [("sh010", 8, 2048, &[1, 10]), ("sh020", 6, 1024, &[1])];
    for (name, spp, max_spp, frames) in want {
        let s = shot_named(&r, name);
        let verdict = s["verdict"]
            .as_str()
            .unwrap_or_else(|| panic!("{name}: {s}"));
        assert!(
            ["within", "over", "inconclusive"].contains(&verdict),
            "{name}: verdict {verdict}"
        );
        let reason = s["verdict_reason"]
            .as_str()
            .expect("a verdict_reason string");
        assert!(!reason.is_empty());
        interval(&s["bias_relmse_ci95"], &format!("{name}: bias_relmse_ci95"));
        assert_eq!(
            s["production"],
            serde_json::json!({ "width": 160, "height": 120, "spp": 48 }),
            "{name}"
        );
        assert!(
            num(
                &s["cost_per_frame_full_core_s"],
                "cost_per_frame_full_core_s"
            ) > 0.0
        );
        match (
            s["equal_error_speedup"].as_f64(),
            s["equal_error_note"].as_str(),
        ) {
            (Some(x), _) => assert!(x > 0.0 && x.is_finite(), "{name}: speedup {x}"),
            (None, Some(note)) => assert!(!note.is_empty()),
            (None, None) => panic!("{name}: neither equal_error_speedup nor equal_error_note"),
        }
        let validated = s["validated"].as_array().unwrap();
        // sh010's keyframes give two renders; sh020 validates its first frame.
        let got: Vec<i64> = validated
            .iter()
            .map(|f| f["frame"].as_i64().unwrap())
            .collect();
        assert_eq!(got, frames, "{name}");
        for f in validated {
            for render in ["reference", "facade"] {
                let n = f[render]["spp"].as_u64().unwrap() as u32;
                assert!(
                    spp <= n && n <= max_spp,
                    "{name} frame {}: the {render} render took {n} spp, outside {spp}..={max_spp}",
                    f["frame"]
                );
            }
            assert!(f["pixels_compared"].as_u64().unwrap() > 100, "{f}");
        }
    }
    eprintln!("shot figures: {:.1} s", t.elapsed().as_secs_f64());
}

/// Check 4: Three verdicts from one sequence: the coarsest Facade against a tight budget is
/// `over` (its bias, about 3e-2 at the capture point, is far above 1e-2 and both renders
/// converge to 1e-3); the same Facade with two samples per pixel at most is
/// `inconclusive` for noise; a finer Facade against the default budget is `within`.
#[test]
fn verdicts_are_over_inconclusive_for_noise_and_within_where_they_should_be() {
    let t = Instant::now();
    let fine = "  - { name: fine, at: [0, 0, 0], resolution: 16, tiles: 1, spp: 16, mesh: \"uniform:4\" }\n";
    let shots = [
        shot("over", "box", "spp: 8, max_spp: 8192, error_budget: 0.01"),
        shot("noisy", "box", "spp: 2, max_spp: 2, error_budget: 0.01"),
        shot("fine", "fine", VALIDATE),
    ]
    .concat();
    let dir = sequence_dir(
        "measure_verdicts",
        &sequence(&format!("{COARSE}{fine}"), &shots, ""),
    );
    run(&dir, "seq.yaml");
    let r = report(&dir);
    let get = |name: &str| {
        let s = shot_named(&r, name);
        (
            s["verdict"].as_str().unwrap().to_string(),
            s["verdict_reason"].as_str().unwrap().to_string(),
            interval(&s["bias_relmse_ci95"], name),
            s["error_budget"].as_f64().unwrap(),
        )
    };
    let (v, why, [lo, _], budget) = get("over");
    assert_eq!(v, "over", "{why}");
    assert!(lo > budget && why.contains("over"), "{why}");
    let (v, why, _, _) = get("noisy");
    assert_eq!(v, "inconclusive", "{why}");
    assert!(why.contains("noise"), "{why}");
    let noisy = shot_named(&r, "noisy");
    for f in noisy["validated"].as_array().unwrap() {
        assert_eq!(f["reference"]["spp"], 2);
        assert_eq!(f["reference"]["converged"], false, "2 spp can't reach 1e-3");
    }
    let (v, why, [_, hi], budget) = get("fine");
    assert_eq!(v, "within", "{why}");
    assert!(hi <= budget && why.contains("within"), "{why}");
    assert_eq!(
        r["totals"]["shots_over_budget"],
        serde_json::json!(["over"])
    );
    assert_eq!(
        r["totals"]["shots_inconclusive"],
        serde_json::json!(["noisy"])
    );
    let md = std::fs::read_to_string(dir.join("out/report/report.md")).unwrap();
    assert!(md.contains("**Over the error budget:** over."), "{md}");
    eprintln!("verdicts: {:.1} s", t.elapsed().as_secs_f64());
}

/// Every figure a report gives a shot and a sweep point is a finite number.
fn assert_finite_report(r: &Value) {
    let t = &r["totals"];
    for k in [
        "projected_cost_full_core_s",
        "projected_cost_with_facades_core_s",
        "savings_percent",
        "worst_bias_relmse_hi",
    ] {
        num(&t[k], &format!("totals.{k}"));
    }
    for s in r["shots"].as_array().unwrap() {
        let name = s["name"].as_str().unwrap();
        for k in [
            "cost_per_frame_full_core_s",
            "cost_per_frame_facade_core_s",
            "projected_cost_full_core_s",
            "projected_cost_facade_core_s",
            "facade_build_core_s",
            "savings_percent",
            "error_relmse",
            "noise_relmse",
            "bias_relmse",
        ] {
            num(&s[k], &format!("{name}.{k}"));
        }
        interval(&s["bias_relmse_ci95"], &format!("{name}.bias_relmse_ci95"));
        for f in s["validated"].as_array().unwrap() {
            for k in ["relmse", "noise_relmse", "bias_relmse"] {
                num(&f[k], &format!("{name} frame {}: {k}", f["frame"]));
            }
            interval(&f["bias_relmse_ci95"], "frame bias_relmse_ci95");
            for render in ["reference", "facade"] {
                for k in [
                    "noise_relmse",
                    "noise_relmse_per_spp",
                    "prepare_core_s",
                    "core_s_per_sample",
                ] {
                    num(&f[render][k], &format!("{name} {render}.{k}"));
                }
            }
        }
    }
    for p in r["sweep"].as_array().unwrap() {
        num(&p["cost_core_s"], "sweep cost_core_s");
        interval(&p["bias_relmse_ci95"], "sweep bias_relmse_ci95");
        num(&p["error_relmse_hi"], "sweep error_relmse_hi");
    }
}

/// Check 5: The extremes of the trade: face resolution 8 and 2048, capture spp 1 and 16384,
/// adaptive tolerance 1e-6 and 0.5, render spp 1 and 16384 give finite figures, and what
/// no Facade can be built with is refused with its place (exit 2, nothing written).
///
/// A 2048-pixel point run through the orchestrator took 79 s on 2 cores (six 2048^2
/// capture tiles and faces written to the cache, 0.9 GB), so it is planned here and baked
/// with `facade bake` (27 s); the orchestrator runs the rest at resolution 8.
#[test]
fn the_extremes_of_the_trade_give_finite_figures_or_a_clear_error() {
    let t = Instant::now();
    let facade = "  - { name: box, at: [0, 0, 0], resolution: 8, tiles: 1, spp: 1, mesh: \"adaptive:0.5\" }\n";
    let shots = shot("sh010", "box", VALIDATE);
    let with_axes = |axes: &str| sequence(facade, &shots, &format!("sweep:\n  axes:\n{axes}"));
    let dir = sequence_dir(
        "measure_extremes",
        &with_axes(
            "    spp: [1, 16384]\n    mesh: [\"adaptive:0.000001\", \"adaptive:0.5\"]\n    render_spp: [1, 16384]\n",
        ),
    );
    run(&dir, "seq.yaml");
    let r = report(&dir);
    assert_eq!(r["sweep"].as_array().unwrap().len(), 2 * 2 * 2);
    assert_finite_report(&r);
    let csv = std::fs::read_to_string(dir.join("out/report/sweep.csv")).unwrap();
    for bad in ["NaN", "inf"] {
        assert!(!csv.contains(bad), "{csv}");
    }
    let ran = t.elapsed().as_secs_f64();

    // Resolution 2048: the sweep plans it (a second capture)...
    std::fs::write(
        dir.join("big.yaml"),
        with_axes("    resolution: [8, 2048]\n"),
    )
    .unwrap();
    let p = plan(&dir, "big.yaml");
    assert_eq!(counts(&p)["capture_tile"], 12);
    assert!(
        p["tasks"]
            .as_array()
            .unwrap()
            .iter()
            .any(|t| t["id"] == "facade_asset/box~res=2048,spp=1,mesh=adaptive:0.5,cut"),
        "no 2048 Facade planned"
    );
    // ...and bake builds it, with finite figures.
    let bake = Instant::now();
    facade_ok(
        &dir,
        &[
            "bake",
            "set.yaml",
            "--at",
            "0,0,0",
            "--res",
            "2048",
            "--spp",
            "1",
            "--mesh",
            "adaptive:0.5",
            "--out",
            "asset2048",
        ],
    );
    let baked = bake.elapsed().as_secs_f64();
    let m = read_json(&dir.join("asset2048/manifest.json"));
    assert_eq!(m["settings"]["capture"]["resolution"], 2048);
    assert!(m["triangles"].as_u64().unwrap() > 0);
    let [near, far] = interval(&m["depth_range"], "depth_range");
    assert!(near > 0.0 && num(&m["sky_distance"], "sky_distance") > far);
    let faces = m["faces"].as_array().unwrap();
    assert_eq!(faces.len(), 6);
    for f in faces {
        for k in ["max_depth_error", "mean_depth_error", "uncovered"] {
            assert!(num(&f[k], k) >= 0.0, "{f}");
        }
        assert!(f["triangles"].as_u64().unwrap() > 0, "{f}");
    }
    std::fs::remove_dir_all(dir.join("asset2048")).unwrap();

    // What no Facade can be built with: exit 2, the file, line and column (the axis's
    // line: a combination that fails points at the axes, which start there), nothing run.
    for (axes, message) in [
        ("    spp: [0, 16384]\n", "samples per pixel"),
        ("    resolution: [8, 12]\n", "power-of-two"),
        ("    resolution: [16384]\n", "face resolution"),
        ("    mesh: [\"adaptive:0\"]\n", "adaptive:TOL"),
        ("    render_spp: [0]\n", "samples per pixel"),
    ] {
        let text = with_axes(axes);
        std::fs::write(dir.join("bad.yaml"), &text).unwrap();
        let n = 1 + text.lines().position(|l| l == axes.trim_end()).unwrap();
        let out = facade_exits(
            &dir,
            &["run", "bad.yaml", "--output", "bad-out", "--cache", "cache"],
            2,
        );
        let at = format!("bad.yaml:{n}:");
        let rest = out
            .stderr
            .split_once(&at)
            .unwrap_or_else(|| panic!("{axes}: no `{at}` in: {}", out.stderr))
            .1;
        let column = rest.split(':').next().unwrap();
        assert!(
            column.parse::<u32>().is_ok_and(|c| c > 0),
            "{axes}: {}",
            out.stderr
        );
        assert!(out.stderr.contains(message), "{axes}: {}", out.stderr);
        assert!(
            !dir.join("bad-out").exists(),
            "{axes}: a refused run wrote its output"
        );
    }
    eprintln!(
        "extremes: run {ran:.1} s, bake at 2048 {baked:.1} s, total {:.1} s",
        t.elapsed().as_secs_f64()
    );
}

// Regressions for bugs found while writing the tests above (reported, not fixed here):
// run them with `cargo test --release --test tests measurement -- --ignored`.

/// validation_render.rs: the next round is `aim.clamp(spp * 1.5, max_half)`, which panics
/// (`min > max`) when a render that has not converged is past two thirds of `max_spp`.
/// The references here stop short of their 0.005 noise target at about 41 spp a half and
/// converge at 62: a max_spp between 84 and 124 panics the task.
#[test]

fn a_render_stopped_by_max_spp_between_rounds_does_not_panic() {
    let fine = "  - { name: fine, at: [0, 0, 0], resolution: 16, tiles: 1, spp: 16, mesh: \"uniform:4\" }\n";
    let shots: String = [90, 100, 110]
        .map(|m| {
            shot(
                &format!("sh{m}"),
                "fine",
                &format!("spp: 8, max_spp: {m}, error_budget: 0.05"),
            )
        })
        .concat();
    let dir = sequence_dir("measure_clamp", &sequence(fine, &shots, ""));
    let r = run(&dir, "seq.yaml");
    for f in report(&dir)["shots"].as_array().unwrap() {
        for v in f["validated"].as_array().unwrap() {
            assert!(v["reference"]["spp"].as_u64().unwrap() <= 110, "{r}");
        }
    }
}

/// report/metrics.rs: a render converges on its own noise (relative to itself), but the
/// verdict adds the Facade render's noise relative to the reference; a Facade brighter
/// than the reference then reads "noise over a quarter of the budget at the max_spp cap;
/// raise validate.max_spp" although both renders converged far below max_spp (raising it
/// changes nothing), and hides an `over` (here the bias is at least 6x the budget).
#[test]

fn a_noise_verdict_names_a_render_that_hit_max_spp() {
    let shot = "  - name: sh010
    frames: [1, 10]
    camera: { position: [0, 0, 0.2], look_at: [0, 0, -1], fov: 50 }
    foreground:
      materials: { grey: { diffuse: [0.6, 0.6, 0.6] } }
      objects: [{ shape: sphere, subdivisions: 2, material: grey, transform: { scale: 0.15, translate: [0, 0, -0.5] } }]
    facade: box
    mode: lighting
    validate: { frames: [first], resolution_scale: 0.25, spp: 8, max_spp: 16384, error_budget: 0.05 }
";
    let facade = "  - { name: box, at: [0, 0, 0], resolution: 16, tiles: 1, spp: 4, mesh: \"adaptive:0.01\" }\n";
    let dir = sequence_dir("measure_noise_reason", &sequence(facade, shot, ""));
    run(&dir, "seq.yaml");
    let r = report(&dir);
    let s = shot_named(&r, "sh010");
    let why = s["verdict_reason"].as_str().unwrap();
    if why.contains("noise") {
        let capped = s["validated"]
            .as_array()
            .unwrap()
            .iter()
            .any(|f| f["reference"]["converged"] == false || f["facade"]["converged"] == false);
        assert!(
            capped,
            "{why}, but every render converged: {:#}",
            s["validated"]
        );
    }
}

/// exec/tasks/shot_metrics.rs: the k-th distinct full-set render is labelled with the k-th
/// validated frame, but renders of frames with the same camera are one task, so after a
/// duplicate the labels shift: frames [5, 10, 1] (10 holds 5's camera) report the
/// render of frame 1 as frame 10, and name its pictures `sh010_10_*.png`.
#[test]

fn validated_frames_keep_their_numbers_when_two_share_a_render() {
    let shot = "  - name: sh010
    frames: [1, 10]
    camera:
      keys:
        - { frame: 1, position: [0, 0, 0.9], look_at: [0, 0, 0], fov: 40 }
        - { frame: 5, position: [0.3, 0, 0.9], look_at: [0, 0, 0], fov: 40 }
    foreground:
      materials: { grey: { diffuse: [0.8, 0.8, 0.8] } }
      objects: [{ shape: sphere, subdivisions: 4, material: grey, transform: { scale: 0.2 } }]
    facade: box
    mode: lighting
    validate: { frames: [5, 10, 1], resolution_scale: 0.25, spp: 8, max_spp: 4096, error_budget: 0.05 }
";
    let dir = sequence_dir("measure_frame_labels", &sequence(COARSE, shot, ""));
    run(&dir, "seq.yaml");
    let r = report(&dir);
    let frames: Vec<i64> = shot_named(&r, "sh010")["validated"]
        .as_array()
        .unwrap()
        .iter()
        .map(|f| f["frame"].as_i64().unwrap())
        .collect();
    assert!(
        frames.contains(&1),
        "frame 1 has its own camera, reported as {frames:?}"
    );
    assert!(dir.join("out/report/img/sh010_1_reference.png").is_file());
}

/// validation_render.rs: halves render `max_spp.div_ceil(2)` samples each, so an odd
/// max_spp is exceeded by one (max_spp 5 renders 6).
#[test]

fn an_odd_max_spp_is_not_exceeded() {
    let dir = sequence_dir(
        "measure_odd_max_spp",
        &sequence(
            COARSE,
            &shot("sh010", "box", "spp: 3, max_spp: 5, error_budget: 0.01"),
            "",
        ),
    );
    run(&dir, "seq.yaml");
    let r = report(&dir);
    for f in shot_named(&r, "sh010")["validated"].as_array().unwrap() {
        for render in ["reference", "facade"] {
            let n = f[render]["spp"].as_u64().unwrap();
            assert!(n <= 5, "the {render} render took {n} spp, max_spp 5");
        }
    }
}
