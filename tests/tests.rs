//! One integration-test binary (as ripgrep does); each module guards one behaviour.

mod common;

mod architecture;
mod cli;
mod closed_form;
mod determinism;
mod facade;
mod facade_scale;
mod farm;
mod faults;
mod fuzz_regressions;
mod limits;
mod living_room;
mod malformed;
mod many_lights;
mod measurement;
mod mitsuba_reference;
mod openjd;
mod orchestrator;
mod properties;
mod robustness;
mod scene_errors;
mod slurm;
mod surfaces;
