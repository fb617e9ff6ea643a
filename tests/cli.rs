//! The `facade` binary: exit codes, messages, and that a failed command writes nothing.

use crate::common::*;
use std::path::Path;
use std::process::{Command, Output};

fn facade(args: &[&str], dir: &Path) -> Output {
    Command::new(facade_bin())
        .args(args)
        .current_dir(dir)
        .output()
        .unwrap()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

#[test]
fn render_writes_the_image_and_its_stats() {
    let dir = temp_dir("cli_render");
    let scene = repo().join("examples/cornell-box/scene.yaml");
    let o = facade(
        &[
            "render",
            scene.to_str().unwrap(),
            "--spp",
            "2",
            "--out",
            "cb.exr",
            "--stats",
            "--aov",
            "albedo,normal",
        ],
        &dir,
    );
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("M samples/s"),
        "--stats prints throughput: {}",
        stderr(&o)
    );
    let img = facade::exr_io::read(&dir.join("cb.exr")).unwrap();
    let mut names: Vec<&str> = img.channels.iter().map(|(n, _)| n.as_str()).collect();
    names.sort();
    assert_eq!(
        names,
        [
            "A", "B", "G", "R", "Z", "albedo.B", "albedo.G", "albedo.R", "normal.X", "normal.Y",
            "normal.Z"
        ]
    );
    // Z at pixel (160, 60): its centre ray meets the back wall (z = -1) at (0.44, 0.92),
    // 4.9 from the camera along the view axis.
    let z = img.channel("Z").unwrap()[60 * 256 + 160];
    assert!((z - 4.9).abs() < 1e-4, "depth {z}");
    let stats: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.join("cb.stats.json")).unwrap()).unwrap();
    assert_eq!(stats["samples"], 256 * 256 * 2);
    assert!(stats["shadow_rays"].as_u64().unwrap() > 0);
    assert!(stats["bvh_memory_bytes"].as_u64().unwrap() > 0);
    // No temporary file is left behind.
    let leftovers: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .filter_map(|e| e.ok())
        .filter(|e| e.file_name().to_string_lossy().contains(".tmp-"))
        .collect();
    assert!(leftovers.is_empty());
}

#[test]
fn a_tile_on_the_command_line_is_an_exr_placed_in_the_full_frame() {
    let dir = temp_dir("cli_tile");
    let scene = repo().join("examples/cornell-box/scene.yaml");
    let s = scene.to_str().unwrap();
    assert!(
        facade(&["render", s, "--spp", "1", "--out", "full.exr"], &dir)
            .status
            .success()
    );
    assert!(
        facade(
            &[
                "render",
                s,
                "--spp",
                "1",
                "--out",
                "tile.exr",
                "--tile",
                "10,20,30,40",
                "--threads",
                "1"
            ],
            &dir
        )
        .status
        .success()
    );
    let full = facade::exr_io::read(&dir.join("full.exr")).unwrap();
    let tile = facade::exr_io::read(&dir.join("tile.exr")).unwrap();
    assert_eq!((tile.x, tile.y, tile.width, tile.height), (10, 20, 30, 40));
    let (fr, tr) = (full.channel("R").unwrap(), tile.channel("R").unwrap());
    for y in 0..40 {
        for x in 0..30 {
            assert_eq!(
                tr[y * 30 + x].to_bits(),
                fr[(20 + y) * 256 + 10 + x].to_bits()
            );
        }
    }
}

#[test]
fn bad_input_exits_2_names_the_place_and_writes_nothing() {
    let dir = temp_dir("cli_bad");
    std::fs::write(dir.join("bad.yaml"), "cameras:\n  main: { position: [0, 0, 3], look_at: [0, 0, 0], fov: 40, resolution: [8, 8], colour: red }\n").unwrap();
    let o = facade(
        &["render", "bad.yaml", "--spp", "4", "--out", "out.exr"],
        &dir,
    );
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("bad.yaml:2:"), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("unknown field `colour`"),
        "{}",
        stderr(&o)
    );
    assert!(!dir.join("out.exr").exists() && !dir.join("out.stats.json").exists());

    let scene = repo().join("examples/cornell-box/scene.yaml");
    let s = scene.to_str().unwrap();
    for (args, says) in [
        (vec!["render", s, "--spp", "0", "--out", "o.exr"], "--spp"),
        (
            vec![
                "render", s, "--spp", "1", "--out", "o.exr", "--camera", "nope",
            ],
            "has no camera `nope`; it has: main",
        ),
        (
            vec![
                "render",
                s,
                "--spp",
                "1",
                "--out",
                "o.exr",
                "--tile",
                "250,0,10,10",
            ],
            "not a non-empty rectangle inside the 256x256 image",
        ),
        (
            vec![
                "render", s, "--spp", "1", "--out", "o.exr", "--tile", "1,2,3",
            ],
            "X,Y,W,H",
        ),
        (
            vec![
                "render",
                s,
                "--spp",
                "1",
                "--out",
                "o.exr",
                "--max-depth",
                "0",
            ],
            "--max-depth",
        ),
        (
            vec!["render", "missing.yaml", "--spp", "1", "--out", "o.exr"],
            "missing.yaml",
        ),
        (
            vec!["render", s, "--spp", "1", "--out", "no/such/dir/o.exr"],
            "does not exist",
        ),
    ] {
        let o = facade(&args, &dir);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {}", stderr(&o));
        assert!(
            stderr(&o).contains(says),
            "{args:?} should say `{says}`: {}",
            stderr(&o)
        );
        assert!(!dir.join("o.exr").exists());
    }
}

#[test]
fn run_renders_the_embedded_scene_without_the_repository() {
    // From an empty folder: the main job needs nothing but the binary.
    let dir = temp_dir("cli_run");
    let o = facade(&["run", "--spp", "2"], &dir);
    assert!(o.status.success(), "{}", stderr(&o));
    let img = facade::exr_io::read(&dir.join("facade-out/cornell-box.exr")).unwrap();
    assert_eq!((img.width, img.height), (256, 256));
}
