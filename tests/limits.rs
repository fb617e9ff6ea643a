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
