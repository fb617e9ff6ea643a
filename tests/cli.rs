//! The `facade` binary: exit codes, messages, and that a failed command writes nothing.

use crate::common::*;

#[test]
fn render_writes_the_image_and_its_stats() {
    let dir = temp_dir("cli_render");
    let scene = cornell_yaml();
    let o = facade_ok(
        &dir,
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
    );
    assert!(
        o.stderr.contains("M samples/s"),
        "--stats prints throughput: {}",
        o.stderr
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
    let stats = read_json(&dir.join("cb.stats.json"));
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
    let scene = cornell_yaml();
    let s = scene.to_str().unwrap();
    facade_ok(&dir, &["render", s, "--spp", "1", "--out", "full.exr"]);
    facade_ok(
        &dir,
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
            "1",
        ],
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
    let o = facade_exits(
        &dir,
        &["render", "bad.yaml", "--spp", "4", "--out", "out.exr"],
        2,
    );
    assert!(o.stderr.contains("bad.yaml:2:"), "{}", o.stderr);
    assert!(o.stderr.contains("unknown field `colour`"), "{}", o.stderr);
    assert!(!dir.join("out.exr").exists() && !dir.join("out.stats.json").exists());

    let scene = cornell_yaml();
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
        let o = facade_exits(&dir, &args, 2);
        assert!(
            o.stderr.contains(says),
            "{args:?} should say `{says}`: {}",
            o.stderr
        );
        assert!(!dir.join("o.exr").exists());
    }
}

#[test]
fn the_embedded_demo_needs_nothing_but_the_binary() {
    // From an empty folder: the main job's sequence and set are compiled in.
    let dir = temp_dir("cli_demo");
    let o = facade_ok(&dir, &["plan", "--format", "json"]);
    let plan: serde_json::Value = serde_json::from_str(&o.stdout).unwrap();
    assert_eq!(plan["sequence"], "night-street");
    let facades = plan["facades"].as_array().unwrap();
    assert!(
        facades
            .iter()
            .any(|f| f["shots"].as_array().unwrap().len() >= 2),
        "two shots share a Facade: {facades:?}"
    );
    assert!(dir.join("facade-out/demo-sequence/sequence.yaml").is_file());
}

#[test]
fn bake_writes_an_asset_a_scene_can_use_and_refuses_bad_settings() {
    let dir = temp_dir("cli_bake");
    let scene = cornell_yaml();
    let s = scene.to_str().unwrap();
    facade_ok(
        &dir,
        &[
            "bake",
            s,
            "--at",
            "0,-0.5,0",
            "--res",
            "16",
            "--tiles",
            "2",
            "--spp",
            "4",
            "--mesh",
            "adaptive:0.01",
            "--discontinuity",
            "keep",
            "--out",
            "asset",
        ],
    );
    let manifest = read_json(&dir.join("asset/manifest.json"));
    assert_eq!(
        manifest["settings"]["capture"]["at"],
        serde_json::json!([0.0, -0.5, 0.0])
    );
    assert_eq!(manifest["settings"]["mesh"]["mode"], "adaptive:0.01");
    assert_eq!(
        manifest["files"].as_object().unwrap().len(),
        15,
        "6 faces, 6 corner maps, mesh, usda, obj"
    );
    std::fs::write(
        dir.join("lit.yaml"),
        "materials:\n  m: { diffuse: [0.5, 0.5, 0.5] }\nobjects:\n  - { shape: sphere, material: m, transform: { scale: 0.1, translate: [0, -0.5, 0] } }\nfacade: { asset: asset, mode: visible }\ncameras:\n  c: { position: [0, -0.5, 0.5], look_at: [0, -0.5, 0], fov: 60, resolution: [16, 16] }\n",
    )
    .unwrap();
    facade_ok(
        &dir,
        &["render", "lit.yaml", "--spp", "4", "--out", "lit.exr"],
    );
    let img = facade::exr_io::read(&dir.join("lit.exr")).unwrap();
    assert!(
        img.channel("A").unwrap().iter().all(|a| *a == 1.0),
        "in visible mode the Facade fills the frame"
    );

    for (args, says) in [
        (vec!["--mesh", "uniform:7"], "divides the face resolution"),
        (vec!["--mesh", "adaptive:-1"], "adaptive:TOL"),
        (vec!["--at", "0,0"], "X,Y,Z"),
        (vec!["--tiles", "17"], "--tiles"),
    ] {
        let mut full = vec![
            "bake",
            s,
            "--at",
            "0,0,0",
            "--res",
            "16",
            "--spp",
            "1",
            "--mesh",
            "uniform:4",
            "--out",
            "bad",
        ];
        for pair in args.chunks(2) {
            let i = full
                .iter()
                .position(|a| *a == pair[0])
                .unwrap_or(full.len());
            if i < full.len() {
                full[i + 1] = pair[1];
            } else {
                full.extend_from_slice(pair);
            }
        }
        let o = facade_exits(&dir, &full, 2);
        assert!(
            o.stderr.contains(says),
            "{args:?} should say `{says}`: {}",
            o.stderr
        );
        assert!(!dir.join("bad").exists(), "nothing is written on bad input");
    }
    // A scene naming a corrupt asset is bad input too, at the line of `asset:`.
    std::fs::write(dir.join("asset/facade.obj"), "tampered").unwrap();
    let o = facade_exits(
        &dir,
        &["render", "lit.yaml", "--spp", "1", "--out", "x.exr"],
        2,
    );
    assert!(
        o.stderr.contains("lit.yaml:5:18") && o.stderr.contains("SHA-256"),
        "{}",
        o.stderr
    );
}

/// A sequence's Facade with a bad setting points at that setting's key and names no
/// command-line flag (it used to say `bad.yaml:4:45: invalid argument --res: ...`).
#[test]
fn a_bad_facade_setting_in_a_sequence_points_at_its_key_not_at_a_flag() {
    let dir = temp_dir("cli_bad_facade_setting");
    std::fs::copy(
        repo().join("examples/cornell-box/scene.yaml"),
        dir.join("set.yaml"),
    )
    .unwrap();
    let shot = "shots:\n  - { name: sh010, frames: [1, 1], camera: { position: [0, 0, 0.2], look_at: [0, 0, -1], fov: 50 }, facade: box }\n";
    for (entry, key, says) in [
        (
            "{ name: box, at: [0, 0, 0], resolution: 24, mesh: \"adaptive:0.01\" }",
            "resolution: ",
            "power-of-two face resolution",
        ),
        (
            "{ name: box, at: [0, 0, 0], resolution: 16, tiles: 17 }",
            "tiles: ",
            "tiles per face side",
        ),
        (
            "{ name: box, at: [0, 0, 0], resolution: 16, mesh: \"uniform:3\" }",
            "mesh: ",
            "divides the face resolution",
        ),
        (
            "{ name: box, at: [0, 0, 0], spp: 0 }",
            "spp: ",
            "expected 1 to 1048576 samples per pixel",
        ),
    ] {
        let text = format!("sequence: test\nset: set.yaml\nfacades:\n  - {entry}\n{shot}");
        std::fs::write(dir.join("bad.yaml"), &text).unwrap();
        let err = facade_exits(&dir, &["plan", "bad.yaml"], 2).stderr;
        // The location is the key's value, as for every sequence error.
        let column = text.lines().nth(3).unwrap().find(key).unwrap() + key.len() + 1;
        assert!(
            err.contains(&format!("bad.yaml:4:{column}: ")) && err.contains(says),
            "expected `{says}` at the value of `{key}` (line 4, column {column}): {err}"
        );
        assert!(
            !err.contains("--") && !err.contains("invalid argument"),
            "a sequence error names no flag: {err}"
        );
    }
}

/// A reader that stops early (`facade plan --format json | head -c 100`) ends the
/// output quietly, as for any Unix tool: no panic, no backtrace.
#[test]
fn a_closed_output_pipe_ends_the_command_quietly() {
    use std::io::Read;
    use std::process::Stdio;
    let dir = temp_dir("cli_closed_pipe");
    let mut child = facade_command(&dir, &["plan", "--format", "json"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut first = [0u8; 64];
    child.stdout.take().unwrap().read_exact(&mut first).unwrap();
    // stdout is dropped here: the pipe is closed with most of the plan unwritten.
    let out = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!stderr.contains("panicked"), "{stderr}");
    assert_ne!(out.status.code(), Some(101), "{stderr}");
}
