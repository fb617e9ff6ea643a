//! Helpers shared by the integration tests.

use facade::render::{self, Image, Prepared, RenderSettings, RenderStats};
use facade::scene::{self, Scene};
use std::path::{Path, PathBuf};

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

/// A fresh empty folder under the target dir, unique per test name.
pub fn temp_dir(name: &str) -> PathBuf {
    let d = repo().join("target/test-tmp").join(name);
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

pub fn load_yaml(yaml: &str, dir: &Path) -> Scene {
    let path = dir.join("scene.yaml");
    std::fs::write(&path, yaml).unwrap();
    scene::load_file(&path).unwrap_or_else(|e| panic!("{}", facade::error::Error::from(e).report()))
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

/// The `facade` binary built for these tests.
pub fn facade_bin() -> PathBuf {
    PathBuf::from(env!("CARGO_BIN_EXE_facade"))
}
