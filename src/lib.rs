//! `facade`: renders film sets, bakes them into Facades (six-face emissive proxies, after
//! Disney's Big Hero 6 technique) and, later, orchestrates whole sequences of shots.
//!
//! Layout: `scene` reads and checks scene files; `render` is the path tracer; `exr_io` and
//! `atomic` do the file output; `cli` resolves command lines into calls of the library.

pub mod atomic;
pub mod cache;
pub mod cli;
pub mod commands;
pub mod cpu_time;
pub mod error;
pub mod exec;
pub mod exr_io;
pub mod facade;
pub mod hash;
pub mod plan;
pub mod progress;
pub mod render;
pub mod report;
pub mod scene;
pub mod sequence;
pub mod settings;
