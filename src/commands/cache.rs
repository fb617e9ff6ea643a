//! `facade cache du` and `facade cache gc SEQ.yaml...`.

use super::Result;
use crate::cache::Cache;
use crate::hash::{ContentHash, TaskKey};
use crate::plan;
use crate::sequence::{self, Overrides, Sequence};
use std::collections::{BTreeMap, HashSet};
use std::path::{Path, PathBuf};

pub(crate) struct DiskUsage {
    /// Bytes per area of the cache (entries, content, specs, tmp, trash).
    pub bytes: BTreeMap<String, u64>,
    pub entries: usize,
}

pub(crate) fn du(cache_dir: &Path) -> Result<DiskUsage> {
    let c = Cache::open(cache_dir)?;
    Ok(DiskUsage {
        bytes: c.disk_usage(),
        entries: c.entry_keys().len(),
    })
}

/// Keys a set of sequences needs.
pub(crate) fn needed_keys(seqs: &[Sequence]) -> HashSet<TaskKey> {
    seqs.iter()
        .flat_map(|s| plan::plan(s).tasks.into_iter().map(|t| t.key))
        .collect()
}

/// Removes from the cache of the first sequence (or `cache`) every entry that none of the
/// sequences needs at any quality preset (a coordinator may have run `--quality final`
/// as well as the default); returns (entries removed, bytes freed).
pub(crate) fn gc(sequences: &[PathBuf], cache: Option<&Path>) -> Result<(usize, u64)> {
    let presets: Vec<String> = sequence::load::config().presets.keys().cloned().collect();
    let mut seqs: Vec<Sequence> = Vec::new();
    for p in sequences {
        for quality in &presets {
            seqs.push(sequence::load_file(
                p,
                &Overrides {
                    cache: cache.map(Path::to_path_buf),
                    quality: Some(quality.clone()),
                    ..Default::default()
                },
            )?);
        }
    }
    let Some(first) = seqs.first() else {
        return Ok((0, 0));
    };
    let c = Cache::open(&first.cache)?;
    let _lock = c.lock()?;
    let scenes: HashSet<ContentHash> = seqs
        .iter()
        .flat_map(|s| std::iter::once(s.set_hash).chain(s.shots.iter().map(|x| x.foreground_hash)))
        .collect();
    Ok(c.gc(&needed_keys(&seqs), &scenes)?)
}
