//! The report task: reads the shots' metrics, builds the report (`report::summary`, pure)
//! and writes `report.json`, `report.md`, `report.csv`, `index.html` and `img/` (the
//! pictures the shot_metrics tasks drew).

use super::{Outcome, Result, TaskInput, read_json, write_file, write_json};
use crate::error::{IoContext, IoOp};
use crate::plan::TaskKind;
use crate::report::images::{self, PICTURES};
use crate::report::metrics::ShotMetrics;
use crate::report::{html, summary};

pub(super) fn run(t: &TaskInput) -> Result<Outcome> {
    let p = t.params.report()?;
    // The shots' own metrics, and a sweep's points (their parameters say which).
    let mut entries = Vec::new();
    let mut points = Vec::new();
    for u in t
        .upstream
        .iter()
        .filter(|u| u.kind == TaskKind::ShotMetrics)
    {
        let mp = u.params.metrics()?;
        match &mp.sweep {
            None => entries.push(u),
            Some(s) => points.push((
                s.clone(),
                read_json::<ShotMetrics>(&t.cache.output(&u.manifest.key, "metrics.json"))?,
            )),
        }
    }
    let metrics: Vec<ShotMetrics> = entries
        .iter()
        .map(|u| read_json(&t.cache.output(&u.manifest.key, "metrics.json")))
        .collect::<Result<_>>()?;
    let sweep = summary::sweep_rows(p, points);
    // Selected Facades: what their facade_select tasks chose, and why.
    let mut selections = std::collections::BTreeMap::new();
    for m in t
        .transitive
        .iter()
        .filter(|m| m.kind == TaskKind::FacadeSelect)
    {
        let s: super::facade_select::Selection =
            read_json(&t.cache.output(&m.key, "selection.json"))?;
        let shown = summary::Selection {
            why: s.why.clone(),
            candidates: s.candidates.len(),
            next_cheaper_failed: s
                .next_cheaper_failed
                .as_ref()
                .map(|c| summary::FailedCandidate {
                    settings: c.settings,
                    cost_core_s: c.cost_core_s,
                    bias_relmse_hi: c.bias_relmse_hi,
                }),
        };
        selections.insert(s.facade.clone(), (s.settings, shown));
    }
    let report = summary::build(p, metrics, sweep, &selections);
    if !report.sweep.is_empty() {
        write_file(
            &t.out.join("sweep.csv"),
            summary::sweep_csv(&report).as_bytes(),
        )?;
    }
    write_json(&t.out.join("report.json"), &report)?;
    write_file(
        &t.out.join("report.md"),
        summary::markdown(&report).as_bytes(),
    )?;
    write_file(&t.out.join("report.csv"), summary::csv(&report).as_bytes())?;
    // Pictures: the metrics tasks made them; the report keeps copies beside index.html.
    let img = t.out.join("img");
    std::fs::create_dir_all(&img).io(IoOp::Create, &img)?;
    let mut pictures: Vec<Vec<(i64, [String; 3])>> = Vec::new();
    for (row, u) in report.shots.iter().zip(&entries) {
        let mut frames = Vec::new();
        for f in &row.metrics.validated {
            let mut names = [String::new(), String::new(), String::new()];
            for (k, what) in PICTURES.iter().enumerate() {
                let src = t
                    .cache
                    .output(&u.manifest.key, &images::frame_picture(f.frame, what));
                if src.exists() {
                    let name = images::report_picture(&row.name, f.frame, what);
                    write_file(&img.join(&name), &std::fs::read(&src).io(IoOp::Read, &src)?)?;
                    names[k] = format!("img/{name}");
                }
            }
            frames.push((f.frame, names));
        }
        pictures.push(frames);
    }
    write_file(
        &t.out.join("index.html"),
        html::page(&report, &pictures).as_bytes(),
    )?;
    Ok(Outcome {
        log: format!(
            "{} shots, savings {:.1}%",
            report.shots.len(),
            report.totals.savings_percent
        ),
        ..Default::default()
    })
}
