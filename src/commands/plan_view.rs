//! `facade plan`: every task of a plan with its key, whether the cache has it and, if
//! not, why it must run; as text, JSON or Graphviz dot.

use super::Result;
use crate::cache::Cache;
use crate::exec::runner::TaskSpec;
use crate::hash::TaskKey;
use crate::plan::{FacadeUse, KeyInput, Plan, TaskKind};
use crate::sequence::Sequence;
use serde::Serialize;
use std::collections::BTreeMap;
use std::fmt::Write as _;

/// How `facade plan` prints a plan.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, clap::ValueEnum)]
pub enum PlanFormat {
    #[default]
    Text,
    Json,
    Dot,
}

/// Whether a planned task's entry is in the cache.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub(crate) enum TaskStatus {
    #[serde(rename = "cached")]
    Cached,
    #[serde(rename = "to run")]
    ToRun,
}

impl TaskStatus {
    pub(crate) fn name(self) -> &'static str {
        match self {
            TaskStatus::Cached => "cached",
            TaskStatus::ToRun => "to run",
        }
    }
}

/// How a task stands before a run: cached, or to run and why.
#[derive(Debug, Serialize)]
pub(crate) struct PlannedTask {
    pub id: String,
    pub kind: TaskKind,
    pub key: TaskKey,
    pub status: TaskStatus,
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
    if let (serde_json::Value::Object(x), serde_json::Value::Object(y)) =
        (&now.params.to_value(), &b.params.to_value())
    {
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

/// Each task of `plan` against the sequence's cache (if there is one yet).
pub(crate) fn plan_status(seq: &Sequence, plan: &Plan) -> Result<Vec<PlannedTask>> {
    let cache = if seq.cache.exists() {
        Some(Cache::open(&seq.cache)?)
    } else {
        None
    };
    // The last spec written for each task id of this sequence (what ran before), to
    // explain rebuilds.
    let mut last: BTreeMap<String, KeyInput> = BTreeMap::new();
    if let Some(c) = &cache {
        let this = std::fs::canonicalize(&seq.path).unwrap_or_default();
        for spec in c.specs::<TaskSpec>() {
            if spec.sequence == this {
                last.insert(spec.id.clone(), spec.key_input);
            }
        }
    }
    Ok(plan
        .tasks
        .iter()
        .map(|t| {
            // Verified as a run would, so plan and run agree on a corrupt entry.
            let cached = cache.as_ref().is_some_and(|c| c.contains_valid(&t.key));
            PlannedTask {
                id: t.id.clone(),
                kind: t.key_input.kind,
                key: t.key,
                status: if cached {
                    TaskStatus::Cached
                } else {
                    TaskStatus::ToRun
                },
                why: (!cached).then(|| why(&t.key_input, last.get(&t.id))),
                upstream: t.key_input.upstream.clone(),
            }
        })
        .collect())
}

/// The plan of `seq` as `facade plan` prints it.
pub(crate) fn format_plan(seq: &Sequence, plan: &Plan, format: PlanFormat) -> Result<String> {
    let status = plan_status(seq, plan)?;
    Ok(match format {
        PlanFormat::Json => json(seq, plan, &status),
        PlanFormat::Dot => dot(seq, plan, &status),
        PlanFormat::Text => text(seq, plan, &status),
    })
}

fn json(seq: &Sequence, plan: &Plan, status: &[PlannedTask]) -> String {
    #[derive(Serialize)]
    struct Out<'a> {
        sequence: &'a str,
        counts: BTreeMap<&'static str, usize>,
        facades: &'a [FacadeUse],
        tasks: &'a [PlannedTask],
    }
    let counts = plan
        .counts()
        .into_iter()
        .map(|(k, v)| (k.name(), v))
        .collect();
    serde_json::to_string_pretty(&Out {
        sequence: &seq.name,
        counts,
        facades: &plan.facades,
        tasks: status,
    })
    .unwrap()
}

fn dot(seq: &Sequence, plan: &Plan, status: &[PlannedTask]) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "digraph \"{}\" {{\n  rankdir=LR;", seq.name);
    for (i, t) in status.iter().enumerate() {
        let colour = match t.status {
            TaskStatus::Cached => "grey",
            TaskStatus::ToRun => "black",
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
    s
}

fn text(seq: &Sequence, plan: &Plan, status: &[PlannedTask]) -> String {
    let mut s = String::new();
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
            .filter(|t| t.kind == k && t.status == TaskStatus::Cached)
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
    for t in status {
        let _ = writeln!(
            s,
            "  {} {:7} {}{}",
            t.key.short(),
            t.status.name(),
            t.id,
            t.why.as_ref().map_or(String::new(), |w| format!("  ({w})"))
        );
    }
    s
}
