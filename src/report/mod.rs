//! Reporting: run events to progress output, shot metrics, the sequence report.

pub mod metrics;
pub mod progress;
pub mod summary;
