//! Bad scene input: each error names file:line:column and what was expected.

use crate::common::*;
use facade::scene::LoadError;
use std::path::Path;

const CAMERA: &str =
    "cameras:\n  main: { position: [0, 0, 3], look_at: [0, 0, 0], fov: 40, resolution: [8, 8] }\n";

/// Loads `yaml` as `dir/scene.yaml` and returns (file, line, column, message) of the error.
fn error_of(yaml: &str, dir: &Path) -> (String, u64, u64, String) {
    let path = dir.join("scene.yaml");
    std::fs::write(&path, yaml).unwrap();
    let (loc, message) = match facade::scene::load_file(&path) {
        Ok(_) => panic!("expected an error for:\n{yaml}"),
        Err(LoadError::Input(e)) => (e.loc, e.message),
        // These print their place first, then what is wrong there.
        Err(e @ (LoadError::EnvironmentMap { .. } | LoadError::Facade { .. })) => {
            let (LoadError::EnvironmentMap { loc, .. } | LoadError::Facade { loc, .. }) = &e else {
                unreachable!()
            };
            let text = e.to_string();
            let message = text.strip_prefix(&format!("{loc}: ")).unwrap_or(&text);
            (loc.clone(), message.to_string())
        }
        Err(other) => panic!("expected an error with a place, got {other}"),
    };
    (
        loc.file.file_name().unwrap().to_string_lossy().into_owned(),
        loc.line,
        loc.column,
        message,
    )
}

/// 1-based line and column of the first occurrence of `needle` in `text`.
fn position_of(text: &str, needle: &str) -> (u64, u64) {
    let at = text
        .find(needle)
        .unwrap_or_else(|| panic!("`{needle}` is not in the YAML"));
    let line = text[..at].matches('\n').count() as u64 + 1;
    let column = (at - text[..at].rfind('\n').map_or(0, |i| i + 1)) as u64 + 1;
    (line, column)
}

/// The error must point at the first occurrence of `at` in the YAML.
#[track_caller]
fn expect(yaml: &str, dir: &Path, at: &str, fragment: &str) {
    let (f, l, c, m) = error_of(yaml, dir);
    let (line, column) = position_of(yaml, at);
    assert_eq!(
        (f.as_str(), l, c),
        ("scene.yaml", line, column),
        "wrong location for `{m}` (expected at `{at}`)"
    );
    assert!(
        m.contains(fragment),
        "message `{m}` should mention `{fragment}`"
    );
}

/// The error must point at a line of another file.
#[track_caller]
fn expect_in(yaml: &str, dir: &Path, file: &str, line: u64, fragment: &str) {
    let (f, l, _, m) = error_of(yaml, dir);
    assert_eq!((f.as_str(), l), (file, line), "wrong location for `{m}`");
    assert!(
        m.contains(fragment),
        "message `{m}` should mention `{fragment}`"
    );
}

#[test]
fn unknown_keys_list_the_valid_ones() {
    let d = temp_dir("err_unknown");
    expect(
        "objectz: []\n",
        &d,
        "objectz",
        "expected one of `materials`, `objects`, `cameras`, `environment`, `sun`, `facade`",
    );
    expect(
        "cameras:\n  main:\n    position: [0, 0, 3]\n    look_at: [0, 0, 0]\n    fov: 40\n    resolutoin: [8, 8]\n",
        &d,
        "resolutoin",
        "unknown field `resolutoin`, expected one of",
    );
}

#[test]
fn wrong_types_and_shapes() {
    let d = temp_dir("err_types");
    expect(
        "cameras:\n  main: { position: [0, 0, 3], look_at: [0, 0, 0], fov: wide, resolution: [8, 8] }\n",
        &d,
        "wide",
        "floating point",
    );
    expect(
        "cameras:\n  main: { position: [0, 3], look_at: [0, 0, 0], fov: 40, resolution: [8, 8] }\n",
        &d,
        "position",
        "length 3",
    );
    expect(
        &format!("objects:\n  - shape: torus\n    material: m\n{CAMERA}"),
        &d,
        "torus",
        "expected one of `rectangle`, `cube`, `sphere`, `obj`",
    );
}

#[test]
fn non_finite_numbers_are_refused_where_written() {
    let d = temp_dir("err_nan");
    expect(
        "cameras:\n  main: { position: [0, .nan, 3], look_at: [0, 0, 0], fov: 40, resolution: [8, 8] }\n",
        &d,
        ".nan",
        "finite",
    );
    expect(
        &format!("materials:\n  m: {{ diffuse: [0.5, .inf, 0.5] }}\n{CAMERA}"),
        &d,
        ".inf",
        "finite",
    );
    std::fs::write(
        d.join("bad.obj"),
        "v 0 0 0\nv 1 0 0\n# note\nv nan 1 0\nf 1 2 3\n",
    )
    .unwrap();
    expect_in(
        &format!(
            "materials:\n  m: {{ diffuse: [0.5, 0.5, 0.5] }}\nobjects:\n  - {{ shape: obj, file: bad.obj, material: m }}\n{CAMERA}"
        ),
        &d,
        "bad.obj",
        4,
        "not finite",
    );
}

#[test]
fn missing_and_unreadable_input_files() {
    let d = temp_dir("err_files");
    expect(
        &format!(
            "materials:\n  m: {{ diffuse: [0.5, 0.5, 0.5] }}\nobjects:\n  - shape: obj\n    file: nowhere.obj\n    material: m\n{CAMERA}"
        ),
        &d,
        "nowhere.obj",
        "cannot read OBJ file",
    );
    std::fs::write(d.join("broken.exr"), b"not an exr").unwrap();
    expect(
        &format!("environment:\n  map: broken.exr\n{CAMERA}"),
        &d,
        "broken.exr",
        "cannot read environment map",
    );
    expect(
        &format!("environment:\n  map: absent.exr\n{CAMERA}"),
        &d,
        "absent.exr",
        "cannot read environment map",
    );
}

#[test]
fn impossible_cameras() {
    let d = temp_dir("err_cameras");
    expect(
        "cameras:\n  main: { position: [0, 0, 3], look_at: [0, 0, 0], fov: 40, resolution: [0, 8] }\n",
        &d,
        "[0, 8]",
        "at least 1x1",
    );
    expect(
        "cameras:\n  main: { position: [1, 2, 3], look_at: [1, 2, 3], fov: 40, resolution: [8, 8] }\n",
        &d,
        "[1, 2, 3], fov",
        "equals the camera `position`",
    );
    expect(
        "cameras:\n  main: { position: [0, 0, 3], look_at: [0, 0, 0], up: [0, 0, 2], fov: 40, resolution: [8, 8] }\n",
        &d,
        "[0, 0, 2]",
        "parallel to the view direction",
    );
    expect(
        "cameras:\n  main: { position: [0, 0, 3], look_at: [0, 0, 0], fov: 180, resolution: [8, 8] }\n",
        &d,
        "180",
        "between 0 and 180",
    );
}

#[test]
fn inconsistent_objects() {
    let d = temp_dir("err_objects");
    expect(
        &format!(
            "materials:\n  white: {{ diffuse: [0.5, 0.5, 0.5] }}\nobjects:\n  - {{ shape: cube, material: whtie }}\n{CAMERA}"
        ),
        &d,
        "whtie",
        "unknown material `whtie`; the scene defines: `white`",
    );
    expect(
        &format!("materials:\n  m: {{ diffuse: [1.5, 0.5, 0.5] }}\n{CAMERA}"),
        &d,
        "[1.5",
        "at most 1",
    );
    expect(
        &format!(
            "objects:\n  - {{ shape: cube, emission: [1, 1, 1], transform: {{ scale: 0 }} }}\n{CAMERA}"
        ),
        &d,
        "0 } }",
        "must not be zero",
    );
    expect(
        &format!(
            "objects:\n  - {{ shape: cube, emission: [1, 1, 1], transform: {{ matrix: [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0]], scale: 2 }} }}\n{CAMERA}"
        ),
        &d,
        "{ matrix",
        "cannot be combined",
    );
    expect(
        &format!("objects:\n  - {{ shape: cube }}\n{CAMERA}"),
        &d,
        "cube",
        "no `material`",
    );
}

/// Makes a FIFO at `path` (opening one for reading blocks until a writer comes).
fn mkfifo(path: &Path) {
    let c = std::ffi::CString::new(path.to_str().unwrap()).unwrap();
    // SAFETY: mkfifo with a valid NUL-terminated path.
    assert_eq!(
        unsafe { libc::mkfifo(c.as_ptr(), 0o600) },
        0,
        "mkfifo {}",
        path.display()
    );
}

/// Runs `facade ARGS` in `dir`, failing (and killing it) if it hasn't ended in 30 s.
fn facade_within_deadline(dir: &Path, args: &[&str]) -> Ran {
    let mut child = spawn_facade(dir, args);
    let start = std::time::Instant::now();
    while child.try_wait().unwrap().is_none() {
        if start.elapsed() > std::time::Duration::from_secs(30) {
            let _ = child.kill();
            panic!("facade {args:?} hung (still running after 30 s)");
        }
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    Ran::from_output(
        format!("facade {args:?}"),
        child.wait_with_output().unwrap(),
    )
}

/// A FIFO (or a directory) given as a scene, a sequence, an OBJ or an environment map is
/// refused at once, naming it, with exit code 2; nothing hangs.
#[test]
fn only_regular_files_are_read_as_input() {
    let d = temp_dir("err_fifo");
    mkfifo(&d.join("fifo.yaml"));
    mkfifo(&d.join("fifo.obj"));
    mkfifo(&d.join("fifo.exr"));
    std::fs::create_dir(d.join("dir.yaml")).unwrap();
    let scene = |body: &str| {
        let name = format!("scene-{}.yaml", body.len());
        std::fs::write(
            d.join(&name),
            format!("materials:\n  m: {{ diffuse: [0.5, 0.5, 0.5] }}\n{body}{CAMERA}"),
        )
        .unwrap();
        name
    };
    let obj = scene("objects:\n  - { shape: obj, file: fifo.obj, material: m }\n");
    let env = scene("environment:\n  map: fifo.exr\n");
    for (args, names) in [
        (vec!["render", "fifo.yaml"], "fifo.yaml"),
        (vec!["render", "dir.yaml"], "dir.yaml"),
        (vec!["render", obj.as_str()], "fifo.obj"),
        (vec!["render", env.as_str()], "fifo.exr"),
        (vec!["plan", "fifo.yaml"], "fifo.yaml"),
    ] {
        let mut full = args.clone();
        if full[0] == "render" {
            full.extend(["--spp", "1", "--out", "out.exr"]);
        }
        let r = facade_within_deadline(&d, &full).exits(2);
        assert!(
            r.stderr.contains(names) && r.stderr.contains("not a regular file"),
            "{full:?}: {}",
            r.stderr
        );
        assert!(
            !d.join("out.exr").exists(),
            "nothing is written for bad input"
        );
    }
}
