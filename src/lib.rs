//! `facade`: renders film sets, bakes them into Facades (six-face emissive proxies, after
//! Disney's Big Hero 6 technique) and orchestrates whole sequences of shots.
//!
//! Layers, each using only those before it:
//!
//! - `error` (the error vocabulary: file locations, input and I/O errors, who is at fault),
//!   `settings` (what a user chooses, one checked type per setting), `hash` (typed
//!   digests), `atomic` (write-then-rename), `fsread` (reading only regular files), `exr_io`
//!   (OpenEXR), `cpu_time`;
//! - `cubemap`: the six faces a Facade is captured into, their frames and corner grid;
//! - `asset`: the Facade asset format (captured faces, face meshes, the asset directory
//!   and its manifest): data and files, no capture or meshing;
//! - `scene`: scene files read and checked into a `Scene` (which may place an asset);
//! - `render`: the path tracer (camera, BVH, lights, the Facade as a light, integrator);
//! - `facade`: making Facades (capture tiles and faces, meshing, `facade bake`);
//! - the orchestrator: `sequence` (sequence files), `plan` (the task DAG), `cache`,
//!   `report` (pure: metrics arithmetic, the report and its formats), `exec` (the
//!   dispatcher, workers and what each task does), `progress` (run events drawn),
//!   `commands` (one module per command);
//! - `cli`: command lines resolved into library calls; it maps a setting or an error back
//!   to the flag that set it (the layers below name settings, not flags).
//!
//! docs/architecture.md describes each module, the layering (checked by
//! tests/architecture.rs) and the path of one sequence from YAML to report.

pub mod asset;
pub mod atomic;
pub mod cache;
pub mod city;
pub mod cli;
pub mod commands;
pub mod cpu_time;
pub mod cubemap;
pub mod error;
pub mod estimate;
pub mod exec;
pub mod exr_io;
pub mod facade;
pub(crate) mod fsread;
#[doc(hidden)]
pub mod fuzzing;
pub mod hash;
pub mod plan;
pub mod progress;
pub mod render;
pub mod report;
pub mod scene;
pub mod sequence;
pub mod settings;
