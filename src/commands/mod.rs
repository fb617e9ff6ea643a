//! The orchestrator's commands, one module per concept, each a small function over the
//! library (sequence loader, planner, cache, scheduler, report) that returns what `cli`
//! prints: [`demo`] (the embedded demo sequence), [`run`] (`facade run`, `run.json`),
//! [`plan_view`] (`facade plan`: status, why, text/JSON/dot), [`task`] (`facade task
//! run`), [`export`] (`facade export openjd`), [`report`] (`facade report`: rebuild,
//! compare), [`cache`] (`facade cache`),
//! [`render`] (`facade render`).

pub(crate) mod cache;
pub mod demo;
pub(crate) mod export;
pub(crate) mod plan_view;
pub(crate) mod render;
pub(crate) mod report;
pub mod run;
pub(crate) mod task;

use crate::cache::CacheError;
use crate::error::{Culprit, InputError, IoError};
use crate::exec::runner::UpstreamError;
use crate::exec::tasks::TaskError;
use crate::hash::TaskKey;
use crate::sequence::LoadError;
use std::path::PathBuf;

/// Why a command failed. Each variant keeps what caused it; `cli` adds flag names.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    #[error(transparent)]
    Sequence(#[from] LoadError),
    #[error(transparent)]
    Cache(#[from] CacheError),
    #[error(transparent)]
    Task(#[from] TaskError),
    #[error(transparent)]
    Io(#[from] IoError),
    /// A file the user named (`run.json`, `report.json`) is missing or malformed.
    #[error(transparent)]
    Input(#[from] InputError),
    /// The output folder can't be created or written.
    #[error("cannot use the output folder {}: {source}", path.display())]
    Output {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// Another run holds the output folder's lock: two runs writing one folder would
    /// mix their files.
    #[error(
        "another facade run is writing to the output folder {} (it holds {}); wait for it or use another output folder",
        path.display(),
        lock.display()
    )]
    OutputBusy { path: PathBuf, lock: PathBuf },
    /// A task run alone finds an upstream entry missing or corrupt.
    #[error("task {}: {source}", key.short())]
    Upstream {
        key: TaskKey,
        #[source]
        source: UpstreamError,
    },
    /// A farm engine would not take the run's jobs.
    #[error(transparent)]
    Slurm(#[from] crate::exec::slurm::SlurmError),
}

impl Error {
    pub(crate) fn culprit(&self) -> Culprit {
        match self {
            Error::Sequence(e) => e.culprit(),
            Error::Cache(e) => e.culprit(),
            Error::Task(e) => e.culprit(),
            Error::Io(_) => Culprit::Machine,
            Error::Input(_) | Error::Output { .. } => Culprit::Input,
            Error::OutputBusy { .. } => Culprit::Busy,
            Error::Slurm(_) => Culprit::Machine,
            // Run it first: the user's to do. A corrupt or unreadable entry is not.
            Error::Upstream {
                source: UpstreamError::Missing(_),
                ..
            } => Culprit::Input,
            Error::Upstream { .. } => Culprit::Machine,
        }
    }

    /// The input error inside, if any (its excerpt is printed under the message).
    pub(crate) fn input_error(&self) -> Option<&InputError> {
        match self {
            Error::Sequence(e) => e.input_error(),
            Error::Input(e) => Some(e),
            _ => None,
        }
    }
}

pub(crate) type Result<T, E = Error> = std::result::Result<T, E>;
