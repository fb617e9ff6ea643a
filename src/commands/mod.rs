//! The orchestrator's commands, one module per concept, each a small function over the
//! library (sequence loader, planner, cache, scheduler, report) that returns what `cli`
//! prints: [`demo`] (the embedded demo sequence), [`run`] (`facade run`, `run.json`),
//! [`plan_view`] (`facade plan`: status, why, text/JSON/dot), [`task`] (`facade task
//! run`), [`report`] (`facade report`: rebuild, compare), [`cache`] (`facade cache`).

pub mod cache;
pub mod demo;
pub mod plan_view;
pub mod report;
pub mod run;
pub mod task;
