//! Execution: the local scheduler ([`runner`]) and what each task does ([`tasks`]).
//! Execution only sends events; reporting turns them into progress and records.

pub mod runner;
pub(crate) mod tasks;
