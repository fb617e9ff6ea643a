//! The module layering of docs/architecture.md, checked on the sources: every top-level
//! module of `src/` may use only the modules below it, so there are no import cycles.

use crate::common;
use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

/// Bottom to top. A module may use modules listed before it, never after.
const LAYERS: &[&str] = &[
    "error", "settings", "hash", "estimate", "atomic", "fsread", "cpu_time", "exr_io", "cubemap",
    "asset", "scene", "city", "render", "facade", "sequence", "plan", "cache", "report", "exec",
    "progress", "commands", "cli", "fuzzing",
];

fn rust_files(dir: &Path, out: &mut Vec<std::path::PathBuf>) {
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            rust_files(&p, out);
        } else if p.extension().is_some_and(|x| x == "rs") {
            out.push(p);
        }
    }
}

/// The top-level modules a file names: `crate::NAME` paths, every name of a `crate::{..}`
/// group (however it is split over lines, nested groups included) and `super::` chains
/// that climb out of the file's top-level module (`depth`: how deep the file's module
/// is, 1 for `src/x.rs` and `src/x/mod.rs`, 2 for `src/x/y.rs`).
fn crate_uses(text: &str, depth: usize) -> BTreeSet<String> {
    let code: String = text
        .lines()
        .map(|l| l.split("//").next().unwrap_or(""))
        .collect::<Vec<_>>()
        .join("\n");
    let ident = |s: &str| -> String {
        s.chars()
            .take_while(|c| c.is_ascii_alphanumeric() || *c == '_')
            .collect()
    };
    let mut out = BTreeSet::new();
    let mut rest = code.as_str();
    while let Some(i) = rest.find("crate::") {
        let after = &rest[i + 7..];
        if let Some(group) = after.strip_prefix('{') {
            // Top-level names of the group: the first identifier after `{` or a comma at
            // depth 1.
            let (mut level, mut expect_name) = (1, true);
            let mut chars = group.char_indices();
            while let Some((k, c)) = chars.next() {
                match c {
                    '{' => level += 1,
                    '}' => {
                        level -= 1;
                        if level == 0 {
                            break;
                        }
                    }
                    ',' if level == 1 => expect_name = true,
                    c if expect_name && (c.is_ascii_alphanumeric() || c == '_') => {
                        let name = ident(&group[k..]);
                        for _ in 1..name.len() {
                            chars.next();
                        }
                        out.insert(name);
                        expect_name = false;
                    }
                    _ => {}
                }
            }
        } else {
            let name = ident(after);
            if !name.is_empty() {
                out.insert(name);
            }
        }
        rest = after;
    }
    let climb = "super::".repeat(depth);
    let mut rest = code.as_str();
    while let Some(i) = rest.find(&climb) {
        let name = ident(&rest[i + climb.len()..]);
        if !name.is_empty() && name != "super" {
            out.insert(name);
        }
        rest = &rest[i + climb.len()..];
    }
    out
}

#[test]
fn modules_use_only_the_layers_below_them() {
    let src = common::repo().join("src");
    let mut uses: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    let mut files = Vec::new();
    rust_files(&src, &mut files);
    for f in files {
        let rel = f.strip_prefix(&src).unwrap();
        let top = rel
            .components()
            .next()
            .unwrap()
            .as_os_str()
            .to_string_lossy()
            .trim_end_matches(".rs")
            .to_string();
        if top == "lib" || top == "main" {
            continue;
        }
        let text = std::fs::read_to_string(&f).unwrap();
        let parts = rel.components().count();
        let is_mod = rel.file_name().is_some_and(|n| n == "mod.rs");
        let depth = if is_mod { parts - 1 } else { parts };
        let entry = uses.entry(top.clone()).or_default();
        for u in crate_uses(&text, depth) {
            if u != top {
                entry.insert(u);
            }
        }
    }
    let rank = |m: &str| LAYERS.iter().position(|l| *l == m);
    let mut wrong = Vec::new();
    for (m, deps) in &uses {
        let Some(rm) = rank(m) else {
            wrong.push(format!(
                "module `{m}` is not in the layer list (add it to LAYERS and docs/architecture.md)"
            ));
            continue;
        };
        for d in deps {
            match rank(d) {
                Some(rd) if rd < rm => {}
                Some(_) => wrong.push(format!("`{m}` uses `{d}`, which is above it")),
                None => wrong.push(format!("`{m}` uses `{d}`, which is not in the layer list")),
            }
        }
    }
    assert!(wrong.is_empty(), "layering broken:\n{}", wrong.join("\n"));
}

#[test]
fn the_layer_check_reads_every_form_of_crate_path() {
    // The check above must be able to fail: paths, groups over several lines, nested
    // groups, comments and `super::` chains out of the module are told apart.
    let text = "use crate::render::Prepared;\nuse crate::{\n    cache::{self, Cache},\n    exec::runner,\n};\n// crate::cli\nuse super::super::plan::Plan;\nuse super::sibling;\n";
    assert_eq!(
        crate_uses(text, 2).into_iter().collect::<Vec<_>>(),
        vec![
            "cache".to_string(),
            "exec".into(),
            "plan".into(),
            "render".into()
        ]
    );
    // From a top-level module, one `super::` already leaves it.
    assert_eq!(
        crate_uses("use super::sibling;", 1)
            .into_iter()
            .collect::<Vec<_>>(),
        vec!["sibling".to_string()]
    );
}
