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

// Automatic selection (docs/measurement.md, "Automatic selection"): shots with
// `facade: auto` under `select_facades`.

/// The preset's Facade settings as the binary reads them (config/default.yaml):
/// (resolution, tiles, spp, mesh, discontinuity, select).
fn preset_facade(quality: &str) -> (u64, u64, u64, String, String, bool) {
    let c = facade::sequence::load::config();
    let f = &c
        .presets
        .get(quality)
        .unwrap_or_else(|| panic!("config/default.yaml has no preset `{quality}`"))
        .facade;
    (
        f.resolution as u64,
        f.tiles as u64,
        f.spp.get() as u64,
        f.mesh.to_string(),
        f.discontinuity.to_string(),
        f.select,
    )
}

/// A Facade's settings in report.json / selection.json: (resolution, tiles, spp, mesh,
/// discontinuity).
#[track_caller]
fn facade_settings(s: &Value) -> (u64, u64, u64, String, String) {
    let c = &s["capture"];
    let m = &s["mesh"];
    (
        c["resolution"].as_u64().unwrap_or_else(|| panic!("{s}")),
        c["tiles"].as_u64().unwrap_or_else(|| panic!("{s}")),
        c["spp"].as_u64().unwrap_or_else(|| panic!("{s}")),
        m["mode"]
            .as_str()
            .unwrap_or_else(|| panic!("{s}"))
            .to_string(),
        m["discontinuity"]
            .as_str()
            .unwrap_or_else(|| panic!("{s}"))
            .to_string(),
    )
}

/// A candidate's label in task ids: `res=R,spp=S,mesh=M,D`.
fn candidate_label(res: u64, spp: u64, mesh: &str, discontinuity: &str) -> String {
    format!("res={res},spp={spp},mesh={mesh},{discontinuity}")
}

fn facade_named<'a>(report: &'a Value, name: &str) -> &'a Value {
    report["facades"]
        .as_array()
        .expect("report.json has `facades`")
        .iter()
        .find(|f| f["name"] == name)
        .unwrap_or_else(|| panic!("report.json has no Facade `{name}`: {report:#}"))
}

/// The outputs of the task `id` of a run in `dir` (its cache entry's `out/`).
#[track_caller]
fn task_out(dir: &Path, run: &Value, id: &str) -> std::path::PathBuf {
    let key = task_record(run, id)["key"].as_str().unwrap().to_string();
    dir.join("cache/entries").join(key).join("out")
}

/// The output hashes of the task `id` (its cache entry's manifest).
#[track_caller]
fn task_output_hashes(dir: &Path, run: &Value, id: &str) -> BTreeMap<String, String> {
    let key = task_record(run, id)["key"].as_str().unwrap().to_string();
    let m = read_json(&dir.join("cache/entries").join(key).join("manifest.json"));
    m["outputs"]
        .as_object()
        .unwrap_or_else(|| panic!("{id}: a manifest without outputs: {m}"))
        .iter()
        .map(|(k, v)| (k.clone(), v.as_str().unwrap().to_string()))
        .collect()
}

/// The ladder docs/measurement.md describes for shots that need `top` (the preset's
/// resolution at most): `top` down to a sixteenth of it, never below 8, coarsest first.
fn ladder(top: u64) -> Vec<u64> {
    (0..=4)
        .rev()
        .map(|k| top >> k)
        .filter(|&r| r >= 8)
        .collect()
}

/// A plan's automatic selection, read from `facade plan --format json`: per
/// facade_select task, its Facade's name and its candidates (from the ids of its
/// upstream facade_asset tasks, `facade_asset/<facade>~res=R,spp=S,mesh=M,D`), by
/// resolution: (spp, mesh, discontinuity).
fn planned_candidates(plan: &Value) -> BTreeMap<String, BTreeMap<u64, (u64, String, String)>> {
    let tasks = plan["tasks"].as_array().unwrap();
    let by_key: BTreeMap<&str, &Value> = tasks
        .iter()
        .map(|t| (t["key"].as_str().unwrap(), t))
        .collect();
    let mut out = BTreeMap::new();
    for t in tasks.iter().filter(|t| t["kind"] == "facade_select") {
        let id = t["id"].as_str().unwrap();
        let name = id.strip_prefix("facade_select/").unwrap().to_string();
        let mut cands = BTreeMap::new();
        for k in t["upstream"].as_array().unwrap() {
            let u = by_key[k.as_str().unwrap()];
            if u["kind"] != "facade_asset" {
                continue;
            }
            let uid = u["id"].as_str().unwrap();
            let label = uid
                .strip_prefix(&format!("facade_asset/{name}~"))
                .unwrap_or_else(|| panic!("{id} reads the asset {uid}"));
            let fields: Vec<&str> = label.split(',').collect();
            assert_eq!(fields.len(), 4, "{uid}");
            let res: u64 = fields[0].strip_prefix("res=").unwrap().parse().unwrap();
            let spp: u64 = fields[1].strip_prefix("spp=").unwrap().parse().unwrap();
            let mesh = fields[2].strip_prefix("mesh=").unwrap().to_string();
            assert!(
                cands
                    .insert(res, (spp, mesh, fields[3].to_string()))
                    .is_none(),
                "{id}: two candidates at resolution {res}"
            );
        }
        out.insert(name, cands);
    }
    out
}

/// The number of capture tiles the plan has for the Facade (or candidate) `name`.
fn capture_tiles_of(plan: &Value, name: &str) -> usize {
    let prefix = format!("capture_tile/{name}/");
    plan["tasks"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|t| t["id"].as_str().unwrap().starts_with(&prefix))
        .count()
}

/// Check 6: `select_facades: false` keeps the preset's settings for an automatic Facade:
/// no facade_select task nor candidates in the plan (the same sequence with the key on
/// has them), one build at the preset's tiles, and report.json gives the Facade the
/// preview preset's settings (read from config/default.yaml) with no selection.
#[test]
fn select_facades_false_keeps_the_presets_settings() {
    let t = Instant::now();
    let (res, tiles, spp, mesh, discontinuity, _) = preset_facade("preview");
    let shots = shot("sh010", "auto", VALIDATE);
    let with = |select: bool| {
        sequence(
            "  []\n",
            &shots,
            &format!("quality: preview\nselect_facades: {select}\n"),
        )
    };
    let dir = sequence_dir("measure_select_off", &with(false));
    std::fs::write(dir.join("on.yaml"), with(true)).unwrap();
    let on = plan(&dir, "on.yaml");
    assert_eq!(
        counts(&on).get("facade_select"),
        Some(&1),
        "the same sequence with select_facades: true selects"
    );

    let p = plan(&dir, "seq.yaml");
    let c = counts(&p);
    assert_eq!(c.get("facade_select").copied().unwrap_or(0), 0, "{c:?}");
    assert_eq!(c["facade_asset"], 1, "one build, no candidates: {c:?}");
    for t in p["tasks"].as_array().unwrap() {
        let id = t["id"].as_str().unwrap();
        assert!(
            !id.contains('~') && !id.contains("/candidate/"),
            "{id}: a candidate with select_facades: false"
        );
    }
    let facades = p["facades"].as_array().unwrap();
    assert_eq!(facades.len(), 1, "{facades:#?}");
    assert_eq!(facades[0]["auto"], true);
    let name = facades[0]["facade"].as_str().unwrap();
    assert_eq!(
        capture_tiles_of(&p, name) as u64,
        6 * tiles * tiles,
        "the preset's {tiles} x {tiles} tiles a face"
    );

    let r = run(&dir, "seq.yaml");
    assert!(
        r["records"]
            .as_array()
            .unwrap()
            .iter()
            .all(|x| x["kind"] != "facade_select"),
        "{r:#}"
    );
    let report = report(&dir);
    let f = facade_named(&report, name);
    assert_eq!(f["auto"], true);
    assert_eq!(f["selection"], Value::Null, "nothing was selected: {f:#}");
    assert_eq!(
        facade_settings(&f["settings"]),
        (res, tiles, spp, mesh, discontinuity),
        "the preview preset's Facade settings: {f:#}"
    );
    let s = shot_named(&report, "sh010");
    assert_eq!(s["facade"], name, "{s}");
    interval(&s["bias_relmse_ci95"], "sh010 bias_relmse_ci95");
    eprintln!("select off: {:.1} s", t.elapsed().as_secs_f64());
}

/// Check 7: With selection on (the preset's default, no key in the sequence), every
/// automatic Facade has one facade_select task whose candidates are the documented ladder:
/// a halving ladder from what its shots need (the preset's resolution for a `lighting`
/// shot; 90 x width / fov rounded up to a power of two for a `visible` one, here 64) down
/// to a sixteenth of it, each at least 8, at the preset's capture spp and mesh, in tiles no
/// larger than the preset's; explicit Facades are built as written. Run: report.json's
/// automatic Facade has one of the candidates' settings, whose own verdict is `within`
/// for its shot, and the explicit Facade has no selection and its settings as written.
#[test]
fn selection_plans_the_ladder_and_chooses_a_passing_candidate() {
    let t = Instant::now();
    let (res, tiles, spp, mesh, discontinuity, select) = preset_facade("preview");
    assert!(select, "the preview preset selects automatic Facades");
    let tile_size = res.div_ceil(tiles);

    // Plan only: two automatic Facades (a lighting shot; a visible shot that needs less
    // than the preset) and an explicit one, at 40x30 production.
    let visible = "  - name: sh030
    frames: [1, 10]
    camera: { position: [0.5, 0.3, 0.5], look_at: [0, 0, 0], fov: 90 }
    foreground:
      materials: { grey: { diffuse: [0.8, 0.8, 0.8] } }
      objects: [{ shape: sphere, subdivisions: 4, material: grey, transform: { scale: 0.2 } }]
    mode: visible
    facade: auto
    validate: { frames: [first], resolution_scale: 0.25, spp: 8, max_spp: 4096, error_budget: 0.05 }
";
    let shots = [
        shot("sh010", "auto", VALIDATE),
        shot("sh020", "box", VALIDATE),
        visible.to_string(),
    ]
    .concat();
    let text =
        sequence(COARSE, &shots, "").replace("resolution: [160, 120]", "resolution: [40, 30]");
    let dir = sequence_dir("measure_select_ladder", &text);
    let p = plan(&dir, "seq.yaml");
    let uses = p["facades"].as_array().unwrap();
    let autos: BTreeMap<String, Vec<String>> = uses
        .iter()
        .filter(|u| u["auto"] == true)
        .map(|u| {
            (
                u["facade"].as_str().unwrap().to_string(),
                u["shots"]
                    .as_array()
                    .unwrap()
                    .iter()
                    .map(|s| s.as_str().unwrap().to_string())
                    .collect(),
            )
        })
        .collect();
    assert_eq!(autos.len(), 2, "two automatic Facades: {uses:#?}");
    let selections = planned_candidates(&p);
    assert_eq!(
        selections.keys().collect::<Vec<_>>(),
        autos.keys().collect::<Vec<_>>(),
        "one facade_select task per automatic Facade, none for `box`"
    );
    assert_eq!(counts(&p)["facade_select"], 2);
    // 90 x 40 / 90 = 40 -> 64 for sh030; sh010 (lighting) needs no more than the preset.
    let need = |shots: &[String]| {
        if shots == ["sh030"] {
            64.min(res)
        } else {
            assert_eq!(shots, ["sh010"]);
            res
        }
    };
    for (name, cands) in &selections {
        let top = need(&autos[name]);
        let got: Vec<u64> = cands.keys().copied().collect();
        assert_eq!(got, ladder(top), "{name} (serving {:?})", autos[name]);
        assert_eq!(*got.last().unwrap(), top, "{name}");
        assert!(got.iter().all(|r| (8..=res).contains(r)), "{name}: {got:?}");
        for w in got.windows(2) {
            assert_eq!(w[1], 2 * w[0], "{name}: not a halving ladder: {got:?}");
        }
        for (&r, (s, m, d)) in cands {
            assert_eq!(
                (s, m.as_str(), d.as_str()),
                (&spp, mesh.as_str(), discontinuity.as_str()),
                "{name} at {r}"
            );
            let variant = format!("{name}~{}", candidate_label(r, spp, &mesh, &discontinuity));
            let per_side = r.div_ceil(tile_size).clamp(1, tiles);
            assert_eq!(
                capture_tiles_of(&p, &variant) as u64,
                6 * per_side * per_side,
                "{variant}: tiles of at most {tile_size} pixels"
            );
            for shot in &autos[name] {
                let id = format!("shot_metrics/{shot}/candidate/{variant}");
                assert!(
                    p["tasks"].as_array().unwrap().iter().any(|t| t["id"] == id),
                    "no {id}"
                );
            }
        }
    }
    assert_eq!(capture_tiles_of(&p, "box"), 6, "`box` is built as written");
    assert!(
        p["tasks"]
            .as_array()
            .unwrap()
            .iter()
            .any(|t| t["id"] == "facade_asset/box")
    );

    // Run: the lighting shot's automatic Facade and the explicit one, at 160x120.
    let shots = [
        shot("sh010", "auto", VALIDATE),
        shot("sh020", "box", VALIDATE),
    ]
    .concat();
    std::fs::write(dir.join("run.yaml"), sequence(COARSE, &shots, "")).unwrap();
    let p = plan(&dir, "run.yaml");
    let selections = planned_candidates(&p);
    assert_eq!(selections.len(), 1, "{selections:?}");
    let (name, cands) = selections.iter().next().unwrap();
    assert_eq!(cands.keys().copied().collect::<Vec<_>>(), ladder(res));
    let r = run(&dir, "run.yaml");
    let report = report(&dir);
    let f = facade_named(&report, name);
    assert_eq!(f["auto"], true);
    let chosen = facade_settings(&f["settings"]);
    assert!(
        cands.contains_key(&chosen.0),
        "{name} got resolution {}, not a candidate's ({:?})",
        chosen.0,
        cands.keys()
    );
    assert_eq!(
        (chosen.2, chosen.3.as_str(), chosen.4.as_str()),
        (spp, mesh.as_str(), discontinuity.as_str())
    );
    assert_eq!(chosen.1, chosen.0.div_ceil(tile_size).clamp(1, tiles));
    let sel = &f["selection"];
    assert_eq!(sel["candidates"], cands.len(), "{sel}");
    assert!(!sel["why"].as_str().unwrap().is_empty(), "{sel}");
    let own = read_json(
        &task_out(
            &dir,
            &r,
            &format!(
                "shot_metrics/sh010/candidate/{name}~{}",
                candidate_label(chosen.0, chosen.2, &chosen.3, &chosen.4)
            ),
        )
        .join("metrics.json"),
    );
    assert_eq!(own["verdict"], "within", "the chosen candidate: {own:#}");
    let s = shot_named(&report, "sh010");
    assert_eq!(s["facade"], name.as_str());
    assert_eq!(s["verdict"], "within", "{}", s["verdict_reason"]);

    let b = facade_named(&report, "box");
    assert_eq!(b["auto"], false);
    assert_eq!(b["selection"], Value::Null, "{b:#}");
    assert_eq!(
        facade_settings(&b["settings"]),
        (8, 1, 4, "uniform:1".to_string(), "cut".to_string()),
        "`box` as written: {b:#}"
    );
    assert_eq!(shot_named(&report, "sh020")["facade"], "box");
    eprintln!("selection ladder: {:.1} s", t.elapsed().as_secs_f64());
}

/// A candidate as its own shot_metrics task measured it:
/// (cost core-s, verdict, upper end of the bias interval).
#[track_caller]
fn candidate_metrics(dir: &Path, run: &Value, shot: &str, variant: &str) -> (f64, String, f64) {
    let id = format!("shot_metrics/{shot}/candidate/{variant}");
    let m = read_json(&task_out(dir, run, &id).join("metrics.json"));
    (
        num(&m["projected_cost_facade_core_s"], &id),
        m["verdict"].as_str().unwrap().to_string(),
        interval(&m["bias_relmse_ci95"], &id)[1],
    )
}

/// Check 8: The selection takes the coarsest (cheapest by construction) candidate that
/// passes, and says which coarser one failed. With a budget of 0.0035 on this shot (a Facade captured at the camera, 0.9
/// from the sphere it lights, at 40x30 and one production frame of 1 spp, so that the
/// build dominates the costs) the coarsest candidate's bias interval reaches about 5e-3
/// to 9e-3 (not `within`) and the next, about 2.4e-3 to 3e-3, passes: the figures of two
/// renderer builds whose random streams differ (the budget was 0.005 until light sampling
/// took 53-bit uniforms, when the coarsest's bound came out at 4.97e-3). Asserted from the candidates' own
/// metrics: the chosen settings are the coarsest `within` candidate's, a coarser one
/// failed, `next_cheaper_failed` is the candidate just coarser than the chosen one, with
/// its cost and bias as measured and its bias over the budget; and the shot itself is
/// `within`.
#[test]
fn selection_takes_the_coarsest_passing_candidate_and_names_the_coarser_failure() {
    let t = Instant::now();
    let budget = 0.0035;
    let (res, _, spp, mesh, discontinuity, _) = preset_facade("preview");
    let shots = shot(
        "sh010",
        "auto",
        &format!("spp: 8, max_spp: 4096, error_budget: {budget}"),
    )
    .replace("frames: [1, 10]", "frames: [1, 1]")
    .replace("resolution_scale: 0.25", "resolution_scale: 1");
    let text = sequence("  []\n", &shots, "quality: preview\n").replace(
        "resolution: [160, 120]\nspp: 32",
        "resolution: [40, 30]\nspp: 1",
    );
    let dir = sequence_dir("measure_select_cheapest", &text);
    let r = run(&dir, "seq.yaml");
    let report = report(&dir);
    let s = shot_named(&report, "sh010");
    let name = s["facade"]
        .as_str()
        .expect("sh010 has a Facade")
        .to_string();
    assert_eq!(s["error_budget"], budget);

    // Every candidate, by its own metrics.
    let cands: Vec<(u64, (f64, String, f64))> = ladder(res)
        .into_iter()
        .map(|r_| {
            let variant = format!("{name}~{}", candidate_label(r_, spp, &mesh, &discontinuity));
            (r_, candidate_metrics(&dir, &r, "sh010", &variant))
        })
        .collect();
    let show = format!("{cands:#?}");
    let (coarsest, (_, v, hi)) = &cands[0];
    assert!(
        v != "within" && *hi > budget,
        "the coarsest candidate ({coarsest}) should fail a budget of {budget}: {show}"
    );
    let passing: Vec<&(u64, (f64, String, f64))> = cands
        .iter()
        .filter(|(_, (_, v, _))| v == "within")
        .collect();
    let cheapest = passing
        .first()
        .unwrap_or_else(|| panic!("no candidate passes: {show}"));
    let f = facade_named(&report, &name);
    let chosen = facade_settings(&f["settings"]);
    assert_eq!(
        chosen.0, cheapest.0,
        "the coarsest passing candidate is {}: {show}",
        cheapest.0
    );
    assert!(chosen.0 > *coarsest, "{show}");

    let failed = &f["selection"]["next_cheaper_failed"];
    assert!(
        !failed.is_null(),
        "a coarser candidate failed and cost less, but next_cheaper_failed is null: {show}\n{f:#}"
    );
    let failed_res = facade_settings(&failed["settings"]).0;
    let k = cands.iter().position(|c| c.0 == chosen.0).unwrap();
    let expected = &cands[k - 1];
    assert_eq!(failed_res, expected.0, "{show}\n{failed:#}");
    let (cost, verdict, hi) = &expected.1;
    assert_ne!(verdict, "within");
    let got_cost = num(&failed["cost_core_s"], "next_cheaper_failed.cost_core_s");
    let got_hi = num(
        &failed["bias_relmse_hi"],
        "next_cheaper_failed.bias_relmse_hi",
    );
    assert!(
        (got_cost - cost).abs() <= 1e-12 * cost.abs(),
        "{got_cost} vs {cost}"
    );
    assert_eq!(got_hi, *hi);
    assert!(got_hi > budget, "{failed:#}: its bias is within {budget}");
    assert!(failed_res < chosen.0);

    assert_eq!(s["verdict"], "within", "{}", s["verdict_reason"]);
    assert!(interval(&s["bias_relmse_ci95"], "sh010")[1] <= budget);
    eprintln!("selection cheapest: {:.1} s", t.elapsed().as_secs_f64());
}

/// Check 9: The shot's Facade renders use the chosen asset: facade_select's outputs are the
/// chosen candidate's asset file for file, the shot's Facade render reads facade_select,
/// and its renders and metrics are those of the chosen candidate's own validation: the
/// same render outputs, and the same bias (to 1e-12), interval and noise.
#[test]
fn shots_render_with_the_chosen_candidates_asset() {
    let t = Instant::now();
    let dir = sequence_dir(
        "measure_select_asset",
        &sequence("  []\n", &shot("sh010", "auto", VALIDATE), ""),
    );
    let r = run(&dir, "seq.yaml");
    let report = report(&dir);
    let s = shot_named(&report, "sh010");
    let name = s["facade"]
        .as_str()
        .expect("sh010 has a Facade")
        .to_string();
    let f = facade_named(&report, &name);
    assert!(!f["selection"].is_null(), "{f:#}");
    let (res, _, spp, mesh, disc) = facade_settings(&f["settings"]);
    let variant = format!("{name}~{}", candidate_label(res, spp, &mesh, &disc));

    // The asset: facade_select's outputs beside selection.json are the candidate's.
    let asset = task_output_hashes(&dir, &r, &format!("facade_asset/{variant}"));
    let mut selected = task_output_hashes(&dir, &r, &format!("facade_select/{name}"));
    assert!(selected.remove("selection.json").is_some());
    assert_eq!(selected, asset, "facade_select outputs the chosen asset");
    let selection =
        read_json(&task_out(&dir, &r, &format!("facade_select/{name}")).join("selection.json"));
    assert_eq!(selection["settings"], f["settings"]);

    // The shot's Facade render reads the selection, and renders what the candidate's did.
    let p = plan(&dir, "seq.yaml");
    let tasks = p["tasks"].as_array().unwrap();
    let key_of = |id: &str| {
        tasks
            .iter()
            .find(|t| t["id"] == id)
            .unwrap_or_else(|| panic!("no {id} in the plan"))["key"]
            .clone()
    };
    let render = "validation_render/sh010/1/facade";
    let upstream = &tasks.iter().find(|t| t["id"] == render).unwrap()["upstream"];
    assert_eq!(
        upstream,
        &serde_json::json!([key_of(&format!("facade_select/{name}"))]),
        "{render} reads the selection"
    );
    assert_eq!(
        task_output_hashes(&dir, &r, render),
        task_output_hashes(&dir, &r, &format!("{render}/{variant}")),
        "the shot's Facade render and the chosen candidate's"
    );

    let own = read_json(
        &task_out(&dir, &r, &format!("shot_metrics/sh010/candidate/{variant}"))
            .join("metrics.json"),
    );
    let close = |a: &Value, b: &Value, what: &str| {
        let (a, b) = (num(a, what), num(b, what));
        assert!(
            (a - b).abs() <= 1e-12,
            "{what}: the shot's {a}, the candidate's {b}"
        );
    };
    close(&s["bias_relmse"], &own["bias_relmse"], "bias_relmse");
    close(&s["noise_relmse"], &own["noise_relmse"], "noise_relmse");
    let (a, b) = (
        interval(&s["bias_relmse_ci95"], "shot"),
        interval(&own["bias_relmse_ci95"], "candidate"),
    );
    for k in 0..2 {
        close(&a[k].into(), &b[k].into(), "bias_relmse_ci95");
    }
    assert_eq!(s["verdict"], own["verdict"]);
    let (fs, fo) = (
        s["validated"].as_array().unwrap(),
        own["validated"].as_array().unwrap(),
    );
    assert_eq!(fs.len(), fo.len());
    for (x, y) in fs.iter().zip(fo) {
        assert_eq!(x["frame"], y["frame"]);
        close(&x["bias_relmse"], &y["bias_relmse"], "frame bias_relmse");
        assert_eq!(x["facade"]["spp"], y["facade"]["spp"]);
        assert_eq!(x["pixels_compared"], y["pixels_compared"]);
    }
    eprintln!("selection asset: {:.1} s", t.elapsed().as_secs_f64());
}

/// The selection depends on deterministic figures only: when it ranked candidates by
/// measured CPU times, candidates within the timing noise of each other (all five pass a
/// budget of 0.05 here, the three coarsest cost within about 15% of each other) were
/// picked at random, and fresh caches of the same sequence chose 16, then 8, 8, 8.
#[test]
fn fresh_runs_of_one_sequence_select_the_same_candidate() {
    let dir = sequence_dir(
        "measure_select_repeat",
        &sequence("  []\n", &shot("sh010", "auto", VALIDATE), ""),
    );
    let mut chosen = BTreeSet::new();
    for k in 0..4 {
        let cache = format!("cache{k}");
        let out = format!("out{k}");
        facade_ok(
            &dir,
            &["run", "seq.yaml", "--output", &out, "--cache", &cache],
        );
        let r = read_json(&dir.join(&out).join("report/report.json"));
        let f = &r["facades"][0];
        chosen.insert(facade_settings(&f["settings"]).0);
    }
    assert_eq!(
        chosen.len(),
        1,
        "four fresh runs chose the resolutions {chosen:?}"
    );
}
