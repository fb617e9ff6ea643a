//! Sizes that can't be allocated, and values out of range, are refused where they are
//! written, before anything is allocated or written (issue 13): exit 2, a place, no files.

use crate::common::*;
use std::path::Path;

const MATERIALS: &str = "materials:\n  m: { diffuse: [0.5, 0.5, 0.5] }\n";

fn camera(resolution: &str) -> String {
    format!(
        "cameras:\n  main: {{ position: [0, 0, 3], look_at: [0, 0, 0], fov: 40, resolution: {resolution} }}\n"
    )
}

/// `facade ARGS` in `dir` exits 2, quickly, saying `says` at `file:line:`.
fn refused(dir: &Path, args: &[&str], at: &str, says: &str) {
    let start = std::time::Instant::now();
    let r = facade_exits(dir, args, 2);
    assert!(
        r.stderr.contains(at) && r.stderr.contains(says),
        "expected `{says}` at `{at}`: {}",
        r.stderr
    );
    assert!(
        start.elapsed().as_secs_f64() < 10.0,
        "refusing took {:?}",
        start.elapsed()
    );
}

#[test]
fn image_sizes_that_cannot_be_allocated_are_refused_at_their_key() {
    let d = temp_dir("limits_images");
    for res in [
        "[100000, 100000]",
        "[4294967295, 1]",
        "[1000000000, 1000000000]",
    ] {
        std::fs::write(d.join("big.yaml"), format!("{MATERIALS}{}", camera(res))).unwrap();
        refused(
            &d,
            &["render", "big.yaml", "--spp", "1", "--out", "big.exr"],
            "big.yaml:4:",
            "the limit is 268435456",
        );
        assert!(!d.join("big.exr").exists());
    }
    // At the limit's side of the line, a render works (and is small enough to run here).
    std::fs::write(
        d.join("ok.yaml"),
        format!("{MATERIALS}{}", camera("[16, 8]")),
    )
    .unwrap();
    facade_ok(&d, &["render", "ok.yaml", "--spp", "1", "--out", "ok.exr"]);
}

#[test]
fn an_environment_map_whose_header_claims_a_huge_image_is_refused_before_reading_it() {
    let d = temp_dir("limits_exr");
    // A valid 4x4 map, then its data and display windows patched to 100000 x 100000.
    std::fs::write(
        d.join("small.yaml"),
        format!("{MATERIALS}{}", camera("[4, 4]")),
    )
    .unwrap();
    facade_ok(
        &d,
        &["render", "small.yaml", "--spp", "1", "--out", "map.exr"],
    );
    let mut bytes = std::fs::read(d.join("map.exr")).unwrap();
    let mut patched = 0;
    for name in [&b"dataWindow\0box2i\0"[..], &b"displayWindow\0box2i\0"[..]] {
        let at = bytes
            .windows(name.len())
            .position(|w| w == name)
            .expect("the EXR header names its windows");
        // After the name and type: a 4-byte size (16), then xMin, yMin, xMax, yMax.
        let v = at + name.len() + 4;
        bytes[v + 8..v + 12].copy_from_slice(&99_999i32.to_le_bytes());
        bytes[v + 12..v + 16].copy_from_slice(&99_999i32.to_le_bytes());
        patched += 1;
    }
    assert_eq!(patched, 2);
    std::fs::write(d.join("huge.exr"), &bytes).unwrap();
    std::fs::write(
        d.join("env.yaml"),
        format!(
            "{MATERIALS}environment:\n  map: huge.exr\n{}",
            camera("[4, 4]")
        ),
    )
    .unwrap();
    refused(
        &d,
        &["render", "env.yaml", "--spp", "1", "--out", "env.exr"],
        "env.yaml:4:",
        "claims 100000x100000 pixels",
    );
}

#[test]
fn sequence_values_out_of_range_are_refused_by_plan_and_run_alike_and_write_nothing() {
    let d = temp_dir("limits_sequence");
    std::fs::copy(cornell_yaml(), d.join("set.yaml")).unwrap();
    let shot = |name: &str, validate: &str| {
        format!(
            "  - {{ name: {name}, frames: [1, 1], camera: {{ position: [0, 0, 0.2], look_at: [0, 0, -1], fov: 50 }}, facade: box{validate} }}\n"
        )
    };
    let seq = |facade: &str, shots: &str| {
        format!("sequence: t\nset: set.yaml\nfacades:\n  - {facade}\nshots:\n{shots}")
    };
    let ok_facade = "{ name: box, at: [0, 0, 0], resolution: 16, tiles: 2, spp: 2 }";
    let long_name = "x".repeat(1 << 20);
    for (text, line, says) in [
        (
            seq(
                "{ name: box, at: [0, 0, 0], resolution: 1073741824 }",
                &shot("sh010", ""),
            ),
            4,
            "face resolution of 1 to 8192",
        ),
        (
            seq(
                ok_facade,
                &shot("sh010", ", validate: { error_budget: -0.1 }"),
            ),
            6,
            "positive error budget",
        ),
        (
            seq(ok_facade, &shot("sh010", ", validate: { spp: 4294967295 }")),
            6,
            "samples per pixel",
        ),
        (
            seq(ok_facade, &shot(&long_name, "")),
            6,
            "shot name of 1 to 200 bytes",
        ),
        (
            format!(
                "resolution: [16384, 16384]\n{}",
                seq(
                    ok_facade,
                    &shot("sh010", ", validate: { resolution_scale: 4 }")
                )
            ),
            7,
            "validation image is too large",
        ),
    ] {
        std::fs::write(d.join("bad.yaml"), &text).unwrap();
        for command in ["plan", "run"] {
            refused(
                &d,
                &[command, "bad.yaml"],
                &format!("bad.yaml:{line}:"),
                says,
            );
            assert!(
                !d.join(".facade-cache").exists() && !d.join("facade-out").exists(),
                "`{command}` wrote files for bad input"
            );
        }
    }
}

#[test]
fn a_colour_beyond_single_precision_is_refused_at_its_place() {
    let d = temp_dir("limits_f32");
    std::fs::write(
        d.join("hot.yaml"),
        format!(
            "materials:\n  m: {{ diffuse: [0.5, 0.5, 0.5] }}\nobjects:\n  - {{ shape: sphere, material: m, emission: [1e39, 1, 1] }}\n{}",
            camera("[4, 4]")
        ),
    )
    .unwrap();
    refused(
        &d,
        &["render", "hot.yaml", "--spp", "1", "--out", "hot.exr"],
        "hot.yaml:4:",
        "within single precision",
    );
}

/// `facade ARGS` in `dir` with the limits of `config` (a FACADE_CONFIG file's text).
fn with_config(dir: &Path, config: &str, args: &[&str]) -> Ran {
    std::fs::write(dir.join("limits.yaml"), config).unwrap();
    Ran::of(facade_command(dir, args).env("FACADE_CONFIG", dir.join("limits.yaml")))
}

#[test]
fn a_valid_scene_with_a_hundred_thousand_materials_loads() {
    let d = temp_dir("limits_materials");
    let mut text = String::from("materials:\n");
    for i in 0..100_000 {
        text += &format!("  m{i}: {{ diffuse: [0.5, 0.5, 0.5] }}\n");
    }
    text += &camera("[8, 8]");
    std::fs::write(d.join("many.yaml"), &text).unwrap();
    facade_ok(
        &d,
        &["render", "many.yaml", "--spp", "1", "--out", "many.exr"],
    );
    // With a lower limit from FACADE_CONFIG, the same file is refused in the limit's terms.
    let r = with_config(
        &d,
        "limits: { yaml_nodes: 1000 }\n",
        &["render", "many.yaml", "--spp", "1", "--out", "few.exr"],
    )
    .exits(2);
    assert!(
        r.stderr.contains("many.yaml:") && r.stderr.contains("limits.yaml_nodes"),
        "{}",
        r.stderr
    );
    assert!(
        !r.stderr.contains("Nodes {"),
        "no debug formatting: {}",
        r.stderr
    );
    assert!(!d.join("few.exr").exists());
}

#[test]
fn limits_are_raised_or_lowered_from_the_file_facade_config_names() {
    let d = temp_dir("limits_config");
    let sphere = "objects: [{ shape: sphere, subdivisions: 4, material: m }]\n";
    std::fs::write(
        d.join("s.yaml"),
        format!("{MATERIALS}{sphere}{}", camera("[16, 8]")),
    )
    .unwrap();
    let render = ["render", "s.yaml", "--spp", "1", "--out", "s.exr"];
    facade_ok(&d, &render);
    // Lowered: each limit is checked at its place and named.
    for (config, at, says) in [
        (
            "limits: { image_pixels: 100 }\n",
            "s.yaml:5:",
            "limits.image_pixels",
        ),
        (
            "limits: { triangles: 1000 }\n",
            "s.yaml:3:",
            "limits.triangles",
        ),
        (
            "limits: { yaml_depth: 2 }\n",
            "s.yaml:",
            "limits.yaml_depth",
        ),
        (
            "limits: { yaml_bytes: 10 }\n",
            "s.yaml",
            "limits.yaml_bytes",
        ),
    ] {
        let r = with_config(&d, config, &render).exits(2);
        assert!(
            r.stderr.contains(at) && r.stderr.contains(says),
            "{config}: expected `{says}` at `{at}`: {}",
            r.stderr
        );
    }
    // Raised: a face resolution over the default is accepted with a config that allows it
    // (checked by `plan`, which allocates nothing).
    std::fs::copy(cornell_yaml(), d.join("set.yaml")).unwrap();
    std::fs::write(
        d.join("seq.yaml"),
        "sequence: t\nset: set.yaml\nfacades:\n  - { name: box, at: [0, 0, 0], resolution: 16384, tiles: 64 }\nshots:\n  - { name: a, frames: [1, 1], camera: { position: [0, 0, 0.2], look_at: [0, 0, -1], fov: 50 }, facade: box }\n",
    )
    .unwrap();
    let r = facade_exits(&d, &["plan", "seq.yaml"], 2);
    assert!(r.stderr.contains("seq.yaml:4:"), "{}", r.stderr);
    with_config(
        &d,
        "limits: { face_resolution: 16384 }\n",
        &["plan", "seq.yaml"],
    )
    .succeeds();
    // A config that is itself wrong is bad input, at its place.
    let r = with_config(&d, "limits: { pixels: 1 }\n", &["plan", "seq.yaml"]).exits(2);
    assert!(
        r.stderr.contains("limits.yaml:1:") && r.stderr.contains("pixels"),
        "{}",
        r.stderr
    );
}

#[test]
fn errors_point_at_the_value_at_fault() {
    let d = temp_dir("limits_tab");
    std::fs::copy(cornell_yaml(), d.join("set.yaml")).unwrap();
    std::fs::write(
        d.join("seq.yaml"),
        "sequence: t\nset: set.yaml\nshots:\n  - name: a\n\tframes: [1, 2]\n",
    )
    .unwrap();
    let r = facade_exits(&d, &["plan", "seq.yaml"], 2);
    assert!(r.stderr.contains("seq.yaml:5:1:"), "a tab: {}", r.stderr);
    // A `keys:` with no list under it: at `keys`, not at `camera`.
    std::fs::write(
        d.join("seq.yaml"),
        "sequence: t\nset: set.yaml\nshots:\n  - name: a\n    frames: [1, 2]\n    camera:\n      keys:\n    foreground: {}\n",
    )
    .unwrap();
    let r = facade_exits(&d, &["plan", "seq.yaml"], 2);
    assert!(
        r.stderr.contains("seq.yaml:7:") && r.stderr.contains("`keys`"),
        "{}",
        r.stderr
    );
    // A zero rotation axis, written as a block: at `axis`, not at `transform`.
    std::fs::write(
        d.join("rot.yaml"),
        format!(
            "{MATERIALS}objects:\n  - shape: cube\n    material: m\n    transform:\n      rotate:\n        axis: [0, 0, 0]\n        degrees: 30\n{}",
            camera("[8, 8]")
        ),
    )
    .unwrap();
    let r = facade_exits(
        &d,
        &["render", "rot.yaml", "--spp", "1", "--out", "r.exr"],
        2,
    );
    assert!(r.stderr.contains("rot.yaml:8:15:"), "{}", r.stderr);
}
