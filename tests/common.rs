//! Helpers shared by the integration tests.

use facade::render::{self, Image, Prepared, RenderSettings, RenderStats};
use facade::scene::{self, Scene};
use std::ops::Deref;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};

pub fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// `../shared/` beside the checkout. CI has it; a test that needs it fails loudly if not.
pub fn shared() -> PathBuf {
    let p = repo().join("../shared");
    assert!(
        p.is_dir(),
        "../shared/ is missing beside the checkout ({}); the reference tests need it",
        p.display()
    );
    p
}

pub fn load_yaml(yaml: &str, dir: &Path) -> Scene {
    let path = dir.join("scene.yaml");
    std::fs::write(&path, yaml).unwrap();
    scene::load_file(&path).unwrap_or_else(|e| panic!("{}", facade::cli::Error::from(e).report()))
}

pub fn render_scene(scene: &Scene, settings: &RenderSettings) -> (Image, RenderStats) {
    let prepared = Prepared::new(scene, settings.camera.as_deref()).unwrap();
    render::render(&prepared, settings).unwrap()
}

pub fn mean_rgb(rgb: &[[f32; 3]]) -> [f64; 3] {
    let mut m = [0f64; 3];
    for p in rgb {
        for c in 0..3 {
            m[c] += p[c] as f64;
        }
    }
    m.map(|v| v / rgb.len() as f64)
}

pub fn rgb_of(image: &Image) -> Vec<[f32; 3]> {
    image.rgba.iter().map(|p| [p[0], p[1], p[2]]).collect()
}

/// Averages `block` x `block` pixel blocks.
pub fn block_average(rgb: &[[f32; 3]], width: usize, height: usize, block: usize) -> Vec<[f64; 3]> {
    let (bw, bh) = (width / block, height / block);
    let mut out = vec![[0f64; 3]; bw * bh];
    for y in 0..bh * block {
        for x in 0..bw * block {
            let o = &mut out[(y / block) * bw + x / block];
            for c in 0..3 {
                o[c] += rgb[y * width + x][c] as f64;
            }
        }
    }
    let n = (block * block) as f64;
    out.iter().map(|p| p.map(|v| v / n)).collect()
}

/// mean((x - y)^2 / (y^2 + 0.01)) over pixels and channels, y the reference.
pub fn rel_mse(x: &[[f64; 3]], y: &[[f64; 3]]) -> f64 {
    assert_eq!(x.len(), y.len());
    let mut s = 0.0;
    for (a, b) in x.iter().zip(y) {
        for c in 0..3 {
            s += (a[c] - b[c]).powi(2) / (b[c] * b[c] + 0.01);
        }
    }
    s / (3 * x.len()) as f64
}

/// The Cornell box scene file, the set most tests use.
pub fn cornell_yaml() -> PathBuf {
    repo().join("examples/cornell-box/scene.yaml")
}

/// A fresh empty folder (a `tempfile::TempDir`), removed when dropped. With
/// `FACADE_KEEP_TEST_DIRS=1` in the environment it is kept, and its path printed.
pub struct TestDir(tempfile::TempDir);

pub fn temp_dir(name: &str) -> TestDir {
    let keep = std::env::var_os("FACADE_KEEP_TEST_DIRS").is_some();
    let d = tempfile::Builder::new()
        .prefix(&format!("facade-{name}-"))
        .disable_cleanup(keep)
        .tempdir()
        .unwrap();
    if keep {
        eprintln!("{name}: keeping {}", d.path().display());
    }
    TestDir(d)
}

impl Deref for TestDir {
    type Target = Path;
    fn deref(&self) -> &Path {
        self.0.path()
    }
}

impl AsRef<Path> for TestDir {
    fn as_ref(&self) -> &Path {
        self.0.path()
    }
}

/// A folder holding the Cornell box as `set.yaml` and `sequence` as `seq.yaml`.
pub fn sequence_dir(name: &str, sequence: &str) -> TestDir {
    let dir = temp_dir(name);
    std::fs::copy(cornell_yaml(), dir.join("set.yaml")).unwrap();
    std::fs::write(dir.join("seq.yaml"), sequence).unwrap();
    dir
}

#[track_caller]
pub fn read_json(path: &Path) -> serde_json::Value {
    let bytes = std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    serde_json::from_slice(&bytes).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// The record `facade run` wrote in `output` (run.json).
#[track_caller]
pub fn run_record(output: &Path) -> serde_json::Value {
    read_json(&output.join("run.json"))
}

/// The entry of run.json's `records` for task `id`.
#[track_caller]
pub fn task_record<'a>(run: &'a serde_json::Value, id: &str) -> &'a serde_json::Value {
    run["records"]
        .as_array()
        .expect("run.json has `records`")
        .iter()
        .find(|r| r["id"] == id)
        .unwrap_or_else(|| panic!("run.json has no record of `{id}`"))
}

/// Number of finished entries in a cache (each is renamed into place whole).
pub fn cache_entries(cache: &Path) -> usize {
    std::fs::read_dir(cache.join("entries")).map_or(0, |d| d.count())
}

/// The `facade` binary built for these tests.
pub fn facade_bin() -> PathBuf {
    PathBuf::from(env!("CARGO_BIN_EXE_facade"))
}

/// `facade ARGS` to be run in `dir`.
pub fn facade_command(dir: &Path, args: &[&str]) -> Command {
    let mut c = Command::new(facade_bin());
    c.args(args).current_dir(dir);
    c
}

/// `facade ARGS` started in `dir`, its stderr piped.
pub fn spawn_facade(dir: &Path, args: &[&str]) -> Child {
    facade_command(dir, args)
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

/// What a finished command did: its exit code (None if a signal ended it) and output.
pub struct Ran {
    pub what: String,
    pub code: Option<i32>,
    pub stdout: String,
    pub stderr: String,
}

impl Ran {
    /// Runs `cmd` to the end.
    pub fn of(cmd: &mut Command) -> Ran {
        let what = format!("{cmd:?}");
        let o = cmd
            .output()
            .unwrap_or_else(|e| panic!("cannot start {what}: {e}"));
        Ran::from_output(what, o)
    }

    pub fn from_output(what: String, o: std::process::Output) -> Ran {
        Ran {
            what,
            code: o.status.code(),
            stdout: String::from_utf8_lossy(&o.stdout).into_owned(),
            stderr: String::from_utf8_lossy(&o.stderr).into_owned(),
        }
    }

    /// Asserts the exit code, showing the command and its stderr if it differs.
    #[track_caller]
    pub fn exits(self, code: i32) -> Ran {
        assert_eq!(
            self.code,
            Some(code),
            "{} exited with {:?}, not {code}; stderr:\n{}",
            self.what,
            self.code,
            self.stderr
        );
        self
    }

    #[track_caller]
    pub fn succeeds(self) -> Ran {
        self.exits(0)
    }
}

/// Runs `facade ARGS` in `dir` and asserts that it succeeds.
#[track_caller]
pub fn facade_ok(dir: &Path, args: &[&str]) -> Ran {
    Ran::of(&mut facade_command(dir, args)).succeeds()
}

/// Runs `facade ARGS` in `dir` and asserts its exit code.
#[track_caller]
pub fn facade_exits(dir: &Path, args: &[&str], code: i32) -> Ran {
    Ran::of(&mut facade_command(dir, args)).exits(code)
}
