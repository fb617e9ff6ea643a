//! `facade export openjd SEQ.yaml --out job.yaml`: the tasks a sequence's cache lacks as
//! an Open Job Description job template (`jobtemplate-2023-09`), for AWS Deadline Cloud
//! and other OpenJD schedulers. Every task runs `facade task run KEY --cache DIR`.
//!
//! OpenJD's dependencies are between steps, not tasks, so tasks are grouped into steps
//! by kind and by depth in the DAG (a task's depth is one more than its deepest
//! upstream's): depths keep the step graph acyclic where kinds alone would not (a
//! selection's candidates are validated before the shots' own renders, which use it).
//! A step waits for every step holding an upstream of one of its tasks, so a task may
//! wait for unrelated tasks of the same stage; docs/farm.md measures what that costs.
//! Early cutoff can't happen: a scheduler runs every task it is given.

use super::Result;
use super::run::store_scenes;
use crate::cache::{Cache, Verification};
use crate::error::{IoContext, IoOp};
use crate::exec::runner::{Origin, spec_of};
use crate::plan::{Plan, TaskKind};
use crate::sequence::Sequence;
use serde::Serialize;
use std::collections::BTreeMap;
use std::path::{Component, Path, PathBuf};

/// OpenJD's limit on the values of one task parameter's list (`_MAX_TASK_PARAM_RANGE_LEN`):
/// a stage with more tasks is split into steps of at most this many.
const MAX_TASKS_PER_STEP: usize = 1024;

#[derive(Serialize)]
#[serde(rename_all = "camelCase")]
struct JobTemplate {
    specification_version: &'static str,
    name: String,
    description: String,
    parameter_definitions: Vec<ParameterDefinition>,
    steps: Vec<Step>,
}

#[derive(Serialize)]
#[serde(rename_all = "camelCase")]
struct ParameterDefinition {
    name: &'static str,
    #[serde(rename = "type")]
    ty: &'static str,
    #[serde(skip_serializing_if = "Option::is_none")]
    object_type: Option<&'static str>,
    #[serde(skip_serializing_if = "Option::is_none")]
    data_flow: Option<&'static str>,
    #[serde(skip_serializing_if = "Option::is_none")]
    default: Option<String>,
    description: &'static str,
}

#[derive(Serialize)]
#[serde(rename_all = "camelCase")]
struct Step {
    name: String,
    #[serde(skip_serializing_if = "Vec::is_empty")]
    dependencies: Vec<Dependency>,
    #[serde(skip_serializing_if = "Option::is_none")]
    parameter_space: Option<ParameterSpace>,
    script: Script,
}

#[derive(Serialize)]
#[serde(rename_all = "camelCase")]
struct Dependency {
    depends_on: String,
}

#[derive(Serialize)]
#[serde(rename_all = "camelCase")]
struct ParameterSpace {
    task_parameter_definitions: Vec<TaskParameter>,
}

#[derive(Serialize)]
struct TaskParameter {
    name: &'static str,
    #[serde(rename = "type")]
    ty: &'static str,
    range: Vec<String>,
}

#[derive(Serialize)]
struct Script {
    actions: Actions,
}

#[derive(Serialize)]
#[serde(rename_all = "camelCase")]
struct Actions {
    on_run: Action,
}

#[derive(Serialize)]
struct Action {
    command: &'static str,
    args: Vec<&'static str>,
}

/// What `export openjd` wrote.
pub(crate) struct Exported {
    pub path: PathBuf,
    pub steps: usize,
    pub tasks: usize,
    pub cached: usize,
    /// Path parameters without a default (the path can't be relative to the template).
    pub need_values: Vec<&'static str>,
}

/// `p` relative to `base` without `..` (what OpenJD accepts as a default), if it is.
fn relative_below(p: &Path, base: &Path) -> Option<String> {
    let p = std::path::absolute(p).ok()?;
    let base = std::path::absolute(base).ok()?;
    let rel = p.strip_prefix(&base).ok()?;
    if rel.components().any(|c| !matches!(c, Component::Normal(_))) {
        return None;
    }
    let s = rel.to_string_lossy().into_owned();
    Some(if s.is_empty() { ".".into() } else { s })
}

/// Writes the template of `plan`'s uncached tasks to `out`, and the specs and scenes
/// those tasks read to the sequence's cache.
pub(crate) fn openjd(seq: &Sequence, plan: &Plan, out: &Path) -> Result<Exported> {
    let cache = Cache::open(&seq.cache)?;
    store_scenes(seq, &cache)?;
    let origin = Origin::of(seq);
    let n = plan.tasks.len();
    let mut depth = vec![0usize; n];
    let mut todo = vec![false; n];
    for (i, t) in plan.tasks.iter().enumerate() {
        // The plan lists upstream tasks first.
        depth[i] = t.upstream.iter().map(|&u| depth[u] + 1).max().unwrap_or(0);
        todo[i] = !matches!(cache.verify(&t.key), Verification::Verified(_));
        if todo[i] {
            cache.write_spec(&t.key, &spec_of(&origin, plan, i))?;
        }
    }
    // Stages: (depth, kind) -> tasks, in pipeline order.
    let mut stages: BTreeMap<(usize, TaskKind), Vec<usize>> = BTreeMap::new();
    for i in (0..n).filter(|&i| todo[i]) {
        stages
            .entry((depth[i], plan.tasks[i].key_input.kind))
            .or_default()
            .push(i);
    }
    let waves_of_kind = |k: TaskKind| stages.keys().filter(|(_, x)| *x == k).count();
    let mut wave_no: BTreeMap<TaskKind, usize> = BTreeMap::new();
    let mut step_of_task = vec![Vec::<String>::new(); n];
    let mut steps: Vec<(Vec<String>, Vec<usize>)> = Vec::new();
    for ((_, kind), tasks) in &stages {
        let w = wave_no.entry(*kind).or_default();
        *w += 1;
        let base = if waves_of_kind(*kind) > 1 {
            format!("{}-{w}", kind.name())
        } else {
            kind.name().to_string()
        };
        let chunks: Vec<&[usize]> = tasks.chunks(MAX_TASKS_PER_STEP).collect();
        let mut names = Vec::new();
        for (c, chunk) in chunks.iter().enumerate() {
            let name = if chunks.len() > 1 {
                format!("{base}-part{}", c + 1)
            } else {
                base.clone()
            };
            names.push(name.clone());
            steps.push((vec![name], chunk.to_vec()));
        }
        for &i in tasks {
            step_of_task[i] = names.clone();
        }
    }
    let mut out_steps = Vec::new();
    for (names, tasks) in &steps {
        let mut deps: Vec<String> = tasks
            .iter()
            .flat_map(|&i| plan.tasks[i].upstream.iter())
            .filter(|&&u| todo[u])
            .flat_map(|&u| step_of_task[u].iter().cloned())
            .collect();
        deps.sort();
        deps.dedup();
        out_steps.push(Step {
            name: names[0].clone(),
            dependencies: deps
                .into_iter()
                .map(|d| Dependency { depends_on: d })
                .collect(),
            parameter_space: Some(ParameterSpace {
                task_parameter_definitions: vec![TaskParameter {
                    name: "Key",
                    ty: "STRING",
                    range: tasks.iter().map(|&i| plan.tasks[i].key.hex()).collect(),
                }],
            }),
            script: Script {
                actions: Actions {
                    on_run: Action {
                        command: "{{Param.Facade}}",
                        args: vec![
                            "task",
                            "run",
                            "{{Task.Param.Key}}",
                            "--cache",
                            "{{Param.CacheDir}}",
                        ],
                    },
                },
            },
        });
    }
    // Last, on one node that sees the sequence's files: copy the report and frames out
    // of the cache (`facade run` finds every task cached).
    let all: Vec<String> = out_steps.iter().map(|s| s.name.clone()).collect();
    out_steps.push(Step {
        name: "publish".into(),
        dependencies: all
            .into_iter()
            .map(|d| Dependency { depends_on: d })
            .collect(),
        parameter_space: None,
        script: Script {
            actions: Actions {
                on_run: Action {
                    command: "{{Param.Facade}}",
                    args: vec![
                        "run",
                        "{{Param.SequenceFile}}",
                        "--cache",
                        "{{Param.CacheDir}}",
                        "--output",
                        "{{Param.OutputDir}}",
                    ],
                },
            },
        },
    });
    let dir = out
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    let mut need_values = Vec::new();
    let mut path_param = |name: &'static str,
                          object: &'static str,
                          flow: &'static str,
                          p: &Path,
                          description: &'static str| {
        let default = relative_below(p, dir);
        if default.is_none() {
            need_values.push(name);
        }
        ParameterDefinition {
            name,
            ty: "PATH",
            object_type: Some(object),
            data_flow: Some(flow),
            default,
            description,
        }
    };
    let params = vec![
        path_param(
            "CacheDir",
            "DIRECTORY",
            "INOUT",
            &seq.cache,
            "The facade cache every node sees (it holds the task specs and scenes).",
        ),
        path_param(
            "SequenceFile",
            "FILE",
            "IN",
            &seq.path,
            "The sequence (read by the publish step only).",
        ),
        path_param(
            "OutputDir",
            "DIRECTORY",
            "OUT",
            &seq.output,
            "Where the publish step writes the report and frames.",
        ),
        ParameterDefinition {
            name: "Facade",
            ty: "STRING",
            object_type: None,
            data_flow: None,
            default: Some("facade".into()),
            description: "The facade binary (an absolute path, or a name on PATH).",
        },
    ];
    let todo_count = todo.iter().filter(|&&t| t).count();
    let name: String = format!("facade {}", seq.name).chars().take(128).collect();
    let template = JobTemplate {
        specification_version: "jobtemplate-2023-09",
        name,
        description: format!(
            "The {todo_count} tasks of sequence {} ({} quality) its cache lacked when exported, one step per stage.",
            seq.name, seq.quality
        ),
        parameter_definitions: params,
        steps: out_steps,
    };
    let yaml = serde_saphyr::to_string(&template).expect("a job template serialises");
    let text = format!(
        "# Written by `facade export openjd`; run with `openjd run {}` (docs/farm.md).\n{yaml}",
        out.display()
    );
    crate::atomic::write_bytes_atomically(out, text.as_bytes()).io(IoOp::Write, out)?;
    Ok(Exported {
        path: out.to_path_buf(),
        steps: template.steps.len(),
        tasks: todo_count,
        cached: n - todo_count,
        need_values,
    })
}
