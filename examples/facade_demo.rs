//! The Facade on the Cornell box, measured:
//!
//!     cargo run --release --example facade_demo
//!
//! Bakes a Facade at the box's centre, lights a small diffuse sphere there with it (the
//! set removed), and compares with the same sphere inside the full set: foreground relMSE
//! at equal spp and converged, triangle counts of uniform and adaptive meshes, bake time,
//! render times; then moves the sphere away from the capture point to measure what the
//! `keep` and `cut` discontinuity modes cost.

use facade::facade::bake::{self, BakeSettings};
use facade::render::{self, Image, Prepared, RenderSettings};
use facade::scene::{self, Scene};
use facade::settings::{
    CaptureSettings, Discontinuity, FacadeSettings, MaxDepth, MeshMode, MeshSettings, Spp,
};
use glam::DVec3;
use std::path::{Path, PathBuf};

const SET: &str = include_str!("cornell-box/scene.yaml");

fn camera(look_at: DVec3) -> String {
    format!(
        "cameras:\n  main: {{ position: [0, 0, 3.9], look_at: [{}, {}, {}], fov: 12, resolution: [64, 64], near: 0.001, far: 100 }}\n",
        look_at.x, look_at.y, look_at.z
    )
}

fn sphere(at: DVec3) -> String {
    format!(
        "  - {{ shape: sphere, subdivisions: 5, material: grey, transform: {{ scale: 0.2, translate: [{}, {}, {}] }} }}\n",
        at.x, at.y, at.z
    )
}

fn full_scene(at: DVec3, dir: &Path) -> Scene {
    let text = SET
        .replacen(
            "materials:\n",
            "materials:\n  grey: { diffuse: [0.8, 0.8, 0.8] }\n",
            1,
        )
        .replacen("objects:\n", &format!("objects:\n{}", sphere(at)), 1);
    let text = text[..text.find("cameras:").unwrap()].to_string() + &camera(at);
    scene::load_str(&text, &dir.join("full.yaml")).unwrap()
}

fn facade_scene(at: DVec3, asset: &str, dir: &Path) -> Scene {
    let text = format!(
        "materials:\n  grey: {{ diffuse: [0.8, 0.8, 0.8] }}\nobjects:\n{}facade: {{ asset: {asset}, mode: lighting }}\n{}",
        sphere(at),
        camera(at)
    );
    scene::load_str(&text, &dir.join("facade.yaml")).unwrap()
}

fn render(s: &Scene, spp: u32, seed: u64) -> (Image, f64) {
    let p = Prepared::new(s, None).unwrap();
    let (img, st) = render::render(
        &p,
        &RenderSettings {
            spp: Spp::new(spp).unwrap(),
            seed,
            ..Default::default()
        },
    )
    .unwrap();
    (img, st.wall_seconds)
}

/// relMSE over the pixels the sphere fully covers in `mask`.
fn rel_mse(x: &Image, y: &Image, mask: &Image) -> f64 {
    let mut s = 0.0;
    let mut n = 0;
    for i in 0..x.rgba.len() {
        if mask.rgba[i][3] == 1.0 {
            for c in 0..3 {
                let (a, b) = (x.rgba[i][c] as f64, y.rgba[i][c] as f64);
                s += (a - b).powi(2) / (b * b + 0.01);
            }
            n += 3;
        }
    }
    s / n as f64
}

fn main() {
    let dir = PathBuf::from("target/facade-demo");
    std::fs::create_dir_all(&dir).unwrap();
    let set = scene::load_str(SET, &dir.join("set.yaml")).unwrap();
    let at = DVec3::ZERO;
    let settings = |mode, discontinuity| BakeSettings {
        facade: FacadeSettings {
            capture: CaptureSettings {
                at,
                resolution: 128,
                tiles: 2,
                spp: Spp::new(256).unwrap(),
                seed: 1,
                max_depth: MaxDepth::Unbounded,
            },
            mesh: MeshSettings {
                mode,
                discontinuity,
                sky_distance: None,
            },
        },
        threads: 0,
    };
    println!("Facade of the Cornell box at {at}, 6 faces x 128^2 px, 2x2 tiles, 256 spp");
    for (name, mode, disc) in [
        (
            "uniform-32",
            MeshMode::Uniform { grid: 32 },
            Discontinuity::Keep,
        ),
        (
            "uniform-128",
            MeshMode::Uniform { grid: 128 },
            Discontinuity::Keep,
        ),
        (
            "adaptive-keep",
            MeshMode::Adaptive { tolerance: 0.01 },
            Discontinuity::Keep,
        ),
        (
            "adaptive-cut",
            MeshMode::Adaptive { tolerance: 0.01 },
            Discontinuity::Cut,
        ),
    ] {
        let baked =
            bake::bake(&set, &settings(mode, disc), &dir.join(name), &|_, _, _| {}).unwrap();
        let m = &baked.manifest;
        let err = m
            .faces
            .iter()
            .map(|f| f.max_depth_error)
            .fold(0.0, f64::max);
        let holes = m.faces.iter().map(|f| f.uncovered).sum::<f64>() / 6.0;
        println!(
            "  {name:14} {:7} triangles, max depth error {err:.2e}, uncovered {:.2}%, bake {:.2} s ({:.2} CPU s)",
            m.triangles,
            holes * 100.0,
            baked.wall_seconds,
            baked.cpu_seconds
        );
    }

    println!("Sphere (r = 0.2, albedo 0.8) at the capture point, 64x64 px, relMSE on the sphere:");
    let full = full_scene(at, &dir);
    let lit = facade_scene(at, "adaptive-keep", &dir);
    let (reference, t_ref) = render(&full, 4096, 99);
    println!("  reference: full set, 4096 spp, {t_ref:.2} s");
    println!("  (error = relMSE against the reference; noise = half the relMSE between two seeds)");
    for spp in [16, 64, 1024] {
        let (a, ta) = render(&full, spp, 1);
        let (a2, _) = render(&full, spp, 2);
        let (b, tb) = render(&lit, spp, 1);
        let (b2, _) = render(&lit, spp, 2);
        println!(
            "  {spp:5} spp: full set error {:.2e} noise {:.2e} in {ta:.3} s | Facade error {:.2e} noise {:.2e} in {tb:.3} s",
            rel_mse(&a, &reference, &b),
            rel_mse(&a, &a2, &b) / 2.0,
            rel_mse(&b, &reference, &b),
            rel_mse(&b, &b2, &b) / 2.0
        );
    }
    let (converged, t) = render(&lit, 4096, 3);
    println!(
        "  Facade converged (4096 spp, {t:.2} s): error {:.2e} (its bias: the sphere's shadow on the set and its occlusion are missing)",
        rel_mse(&converged, &reference, &converged)
    );

    println!(
        "Sphere moved away from the capture point (parallax), Facade vs full set at 1024 spp:"
    );
    for offset in [DVec3::new(0.3, 0.0, 0.3), DVec3::new(-0.5, 0.3, 0.5)] {
        let (reference, _) = render(&full_scene(offset, &dir), 1024, 7);
        for asset in ["adaptive-keep", "adaptive-cut", "uniform-32"] {
            let (b, _) = render(&facade_scene(offset, asset, &dir), 1024, 7);
            println!(
                "  offset {offset}: {asset:14} relMSE {:.2e}",
                rel_mse(&b, &reference, &b)
            );
        }
    }
}
