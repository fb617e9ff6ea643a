//! The demo sequence compiled into the binary (`jobs/demo/`), what `facade run` and
//! `facade plan` use without a sequence file.

use super::Result;
use crate::error::{IoContext, IoOp};
use std::path::{Path, PathBuf};

pub(crate) const DEMO_SEQUENCE: &str = include_str!("../../jobs/demo/sequence.yaml");
pub(crate) const DEMO_SET: &str = include_str!("../../jobs/demo/street.yaml");

/// Writes the embedded demo into `dir` (unchanged files are left alone) and returns the
/// sequence path.
pub fn materialise_demo(dir: &Path) -> Result<PathBuf> {
    std::fs::create_dir_all(dir).io(IoOp::Create, dir)?;
    for (name, text) in [("sequence.yaml", DEMO_SEQUENCE), ("street.yaml", DEMO_SET)] {
        let p = dir.join(name);
        if std::fs::read_to_string(&p).ok().as_deref() != Some(text) {
            crate::atomic::write_bytes_atomically(&p, text.as_bytes()).io(IoOp::Write, &p)?;
        }
    }
    Ok(dir.join("sequence.yaml"))
}
