//! The sequence report, pure: shot metrics from pixels and costs ([`metrics`]), the
//! report from the shots' metrics and its text forms ([`summary`]: JSON, Markdown, CSV),
//! `index.html` ([`html`]) and its pictures ([`images`]). It reads and writes no file:
//! the shot_metrics and report tasks (`exec::tasks`) do the I/O.

pub(crate) mod flip;
pub(crate) mod html;
pub(crate) mod images;
pub(crate) mod metrics;
pub(crate) mod summary;
