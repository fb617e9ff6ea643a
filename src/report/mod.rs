//! Reporting: run events to progress output, shot metrics, the sequence report.

pub mod html;
pub mod images;
pub mod metrics;
pub mod progress;
pub mod summary;
