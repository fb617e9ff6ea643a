//! Numerical robustness: scale, distance from the origin, degenerate and extreme input.

use crate::common::*;
use facade::render::RenderSettings;
use facade::scene::Scene;
use facade::settings::Spp;
use glam::DVec3;

/// The Cornell box with every position mapped by p -> p * scale + offset.
fn transformed(scale: f64, offset: DVec3) -> Scene {
    let mut s = facade::scene::load_file(&repo().join("examples/cornell-box/scene.yaml")).unwrap();
    for m in &mut s.meshes {
        for p in &mut m.positions {
            *p = *p * scale + offset;
        }
    }
    for c in &mut s.cameras {
        c.position = c.position * scale + offset;
        c.near *= scale;
        c.far *= scale;
    }
    s
}

#[test]
fn scaled_and_far_away_sets_render_the_same_image() {
    let settings = RenderSettings {
        spp: Spp::new(32).unwrap(),
        seed: 3,
        ..Default::default()
    };
    let (base, _) = render_scene(&transformed(1.0, DVec3::ZERO), &settings);
    let base_rgb = rgb_of(&base);
    let base_blocks = block_average(&base_rgb, 256, 256, 8);
    let (other_seed, _) = render_scene(
        &transformed(1.0, DVec3::ZERO),
        &RenderSettings {
            seed: 4,
            ..settings.clone()
        },
    );
    let noise = rel_mse(
        &block_average(&rgb_of(&other_seed), 256, 256, 8),
        &base_blocks,
    );
    for (scale, offset) in [
        (1e4, DVec3::ZERO),
        (1e-3, DVec3::ZERO),
        (1.0, DVec3::new(1e5, -1e5, 1e5)),
        (1e4, DVec3::new(3e6, 0.0, -2e6)),
    ] {
        let (img, _) = render_scene(&transformed(scale, offset), &settings);
        let rgb = rgb_of(&img);
        let err = rel_mse(&block_average(&rgb, 256, 256, 8), &base_blocks);
        let (m, mb) = (mean_rgb(&rgb), mean_rgb(&base_rgb));
        eprintln!(
            "scale {scale:e}, offset {offset}: relMSE {err:.2e} vs seed noise {noise:.2e}, mean {m:?}"
        );
        for c in 0..3 {
            assert!(
                (m[c] - mb[c]).abs() / mb[c] < 1e-3,
                "scale {scale}, offset {offset}: mean {m:?} vs {mb:?}"
            );
        }
        // Same seed: the same paths wherever rounding lets them be (measured: relMSE
        // ~1e-9, a millionth of the seed-to-seed noise). A transformed set may change a
        // few paths, never a sizeable share: more than 1% of them changing (light leaks,
        // self-shadowing, a random stream that depends on position) would show as
        // relMSE above noise / 100.
        assert!(
            err < 0.01 * noise,
            "scale {scale}, offset {offset}: relMSE {err:.2e} vs seed noise {noise:.2e}"
        );
        let z_ratio = img.z[128 * 256 + 128] as f64 / (base.z[128 * 256 + 128] as f64 * scale);
        assert!(
            (z_ratio - 1.0).abs() < 1e-4,
            "depth must scale with the set: ratio {z_ratio}"
        );
    }
}

#[test]
fn degenerate_triangles_are_skipped_and_counted() {
    let dir = temp_dir("degenerate");
    std::fs::write(
        dir.join("tri.obj"),
        "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 2 0 0\nv 3 0 0\nf 1 2 3\nf 1 2 4\nf 2 2 3\nf 1 4 5\n",
    )
    .unwrap();
    let scene = load_yaml(
        "materials:\n  m: { diffuse: [0.5, 0.5, 0.5] }\nobjects:\n  - { shape: obj, file: tri.obj, material: m }\ncameras:\n  c: { position: [0, 0, 3], look_at: [0, 0, 0], fov: 40, resolution: [4, 4] }\n",
        &dir,
    );
    assert_eq!(scene.triangle_count(), 1);
    assert_eq!(scene.warnings.len(), 1);
    assert!(
        scene.warnings[0].contains("skipped 3 degenerate"),
        "{:?}",
        scene.warnings
    );
}

/// Radiance near the top of f32: inside an emitting room of albedo 0.9 a path's sum
/// passes f32::MAX after about ten bounces, so some samples overflow and some don't.
/// The overflowing ones are dropped and counted; they never reach the image.
#[test]
fn extreme_radiance_never_writes_non_finite_pixels() {
    let dir = temp_dir("extreme_radiance");
    let scene = load_yaml(
        "materials:\n  m: { diffuse: [0.9, 0.9, 0.9] }\nobjects:\n  - shape: cube\n    material: m\n    emission: [5.0e37, 5.0e37, 5.0e37]\n    flip_normals: true\n    transform: { scale: 2 }\ncameras:\n  c: { position: [0, 0, 1.5], look_at: [0, 0, 0], fov: 60, resolution: [16, 16] }\n",
        &dir,
    );
    let (img, stats) = render_scene(
        &scene,
        &RenderSettings {
            spp: Spp::new(16).unwrap(),
            ..Default::default()
        },
    );
    assert!(
        img.rgba.iter().all(|p| p.iter().all(|v| v.is_finite())),
        "a non-finite value reached the image"
    );
    eprintln!(
        "max {:?} dropped {}",
        img.rgba.iter().map(|p| p[0]).fold(0f32, f32::max),
        stats.nonfinite_samples_dropped
    );
    assert!(
        stats.nonfinite_samples_dropped > 0,
        "this scene overflows f32 on some paths; they must be counted"
    );
    let sum: f64 = img.rgba.iter().map(|p| p[0] as f64).sum();
    assert!(sum > 1e37, "the finite samples must still be kept ({sum})");
}
