//! The module layering of docs/architecture.md, checked on the sources: every top-level
//! module of `src/` may use only the modules below it, so there are no import cycles.

use crate::common;
use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

/// Bottom to top. A module may use modules listed before it, never after.
const LAYERS: &[&str] = &[
    "error", "settings", "hash", "atomic", "cpu_time", "exr_io", "cubemap", "asset", "scene",
    "render", "facade", "sequence", "plan", "cache", "report", "exec", "progress", "commands",
    "cli",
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

/// `crate::NAME` mentions in a file, outside comments.
fn crate_uses(text: &str) -> BTreeSet<String> {
    let mut out = BTreeSet::new();
    for line in text.lines() {
        let code = line.split("//").next().unwrap_or("");
        let mut rest = code;
        while let Some(i) = rest.find("crate::") {
            let name: String = rest[i + 7..]
                .chars()
                .take_while(|c| c.is_ascii_alphanumeric() || *c == '_')
                .collect();
            if !name.is_empty() {
                out.insert(name);
            }
            rest = &rest[i + 7..];
        }
        // `use crate::{a, b::c}` groups.
        if let Some(i) = code.find("crate::{") {
            for part in code[i + 8..].split([',', '}']) {
                let name: String = part
                    .trim()
                    .chars()
                    .take_while(|c| c.is_ascii_alphanumeric() || *c == '_')
                    .collect();
                if !name.is_empty() {
                    out.insert(name);
                }
            }
        }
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
        let entry = uses.entry(top.clone()).or_default();
        for u in crate_uses(&text) {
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
    // The check above must be able to fail: paths, groups and comments are told apart.
    let uses = crate_uses(
        "use crate::render::Prepared;\nuse crate::{cache, exec::runner};\n// crate::cli\n",
    );
    assert_eq!(
        uses.into_iter().collect::<Vec<_>>(),
        vec!["cache".to_string(), "exec".into(), "render".into()]
    );
}
