//! What the fuzz targets (fuzz/, `facade::fuzzing`) found, replayed: every file of
//! tests/data/fuzz/<target>/ is an input that once made that target's loader panic, abort
//! or hang, and must now return. The seed corpus (fuzz/corpus/<target>/) is replayed too:
//! those are valid files, which the loaders must accept (so a target that rejects
//! everything, and would fuzz nothing but its first check, fails here).

use crate::common;
use facade::fuzzing::Target;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// The target of a folder of inputs, by the folder's name.
fn target(dir: &Path) -> Target {
    let name = dir.file_name().unwrap().to_string_lossy();
    facade::fuzzing::TARGETS
        .iter()
        .find(|(n, _)| *n == name)
        .unwrap_or_else(|| panic!("{}: no fuzz target of that name", dir.display()))
        .1
}

/// Each input file under `root`/<target>/ with its target, sorted.
fn inputs(root: &Path) -> Vec<(PathBuf, Target)> {
    let mut out = Vec::new();
    for d in std::fs::read_dir(root).unwrap() {
        let d = d.unwrap().path();
        if !d.is_dir() {
            continue;
        }
        let f = target(&d);
        for file in std::fs::read_dir(&d).unwrap() {
            let file = file.unwrap().path();
            if file.is_file() && !file.file_name().unwrap().to_string_lossy().starts_with('.') {
                out.push((file, f));
            }
        }
    }
    out.sort_by(|a, b| a.0.cmp(&b.0));
    out
}

/// Runs `f` on the file, returning what it returned or why it did not.
fn replay(file: &Path, f: Target) -> Result<bool, String> {
    let bytes = std::fs::read(file).unwrap();
    let start = Instant::now();
    let r = std::panic::catch_unwind(|| f(&bytes)).map_err(|p| {
        p.downcast_ref::<String>()
            .cloned()
            .or_else(|| p.downcast_ref::<&str>().map(|s| s.to_string()))
            .unwrap_or_default()
    });
    // A hang the fuzzer found (its -timeout is 10 s) must be gone too.
    if start.elapsed() > Duration::from_secs(5) {
        return Err(format!("took {:.1} s", start.elapsed().as_secs_f64()));
    }
    r.map_err(|m| format!("panicked: {m}"))
}

#[test]
fn every_input_a_fuzz_target_crashed_on_now_returns() {
    let root = common::repo().join("tests/data/fuzz");
    let inputs = inputs(&root);
    assert!(!inputs.is_empty(), "{}: no inputs", root.display());
    let failed: Vec<String> = inputs
        .iter()
        .filter_map(|(file, f)| {
            replay(file, *f)
                .err()
                .map(|e| format!("{}: {e}", file.display()))
        })
        .collect();
    assert!(failed.is_empty(), "{}", failed.join("\n"));
}

#[test]
fn the_seed_corpus_is_accepted_by_its_loaders() {
    let root = common::repo().join("fuzz/corpus");
    let inputs = inputs(&root);
    for (name, _) in facade::fuzzing::TARGETS {
        assert!(
            inputs
                .iter()
                .any(|(file, _)| file.parent().unwrap().ends_with(name)),
            "fuzz target {name} has no seeds in {}",
            root.display()
        );
    }
    let refused: Vec<String> = inputs
        .iter()
        .filter_map(|(file, f)| match replay(file, *f) {
            Ok(true) => None,
            Ok(false) => Some(format!("{}: refused", file.display())),
            Err(e) => Some(format!("{}: {e}", file.display())),
        })
        .collect();
    assert!(refused.is_empty(), "{}", refused.join("\n"));
}
