//! The Facade builder: capture, meshing, seams, asset, and the Facade as a light.

use crate::common::*;
use facade::asset::{self, FaceCapture, FaceMesh};
use facade::cubemap::{self, Face};
use facade::facade::bake::{self, BakeSettings};
use facade::facade::capture::Rig;
use facade::facade::mesh;
use facade::render::RenderSettings;
use facade::scene::Scene;
use facade::settings::{
    CaptureSettings, Discontinuity, FacadeSettings, MaxDepth, MeshMode, MeshSettings, Spp,
};
use glam::DVec3;
use std::collections::{HashMap, HashSet};

fn cornell() -> Scene {
    facade::scene::load_file(&repo().join("examples/cornell-box/scene.yaml")).unwrap()
}

fn capture(at: DVec3, resolution: u32, tiles: u32, spp: u32) -> CaptureSettings {
    CaptureSettings {
        at,
        resolution,
        tiles,
        spp: Spp::new(spp).unwrap(),
        seed: 5,
        max_depth: MaxDepth::Unbounded,
    }
}

pub fn capture_all(set: &Scene, s: CaptureSettings) -> Vec<FaceCapture> {
    let mut rig = Rig::new(set, s).unwrap();
    Face::ALL
        .iter()
        .map(|f| rig.capture_face(*f, 0).unwrap().0)
        .collect()
}

fn mesh_all(
    caps: &[FaceCapture],
    mode: MeshMode,
    discontinuity: Discontinuity,
) -> (Vec<FaceMesh>, f64) {
    let sky = bake::sky_distance(None, bake::depth_range(caps));
    let ms = MeshSettings {
        mode,
        discontinuity,
        sky_distance: None,
    };
    (
        caps.iter()
            .map(|c| mesh::mesh_face(c, &ms, sky).unwrap().0)
            .collect(),
        sky,
    )
}

#[test]
fn tiles_assemble_to_exactly_the_whole_face() {
    let set = cornell();
    let whole = capture_all(&set, capture(DVec3::new(0.1, 0.2, 0.3), 24, 1, 2));
    let tiled = capture_all(&set, capture(DVec3::new(0.1, 0.2, 0.3), 24, 5, 2));
    for (a, b) in whole.iter().zip(&tiled) {
        assert_eq!(a.rgba, b.rgba, "face {}", a.face.name());
        let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&a.z), bits(&b.z));
        assert_eq!(bits(&a.corners), bits(&b.corners));
    }
}

/// World-space key of a vertex (exact bits).
fn key(at: DVec3, p: glam::Vec3) -> [u64; 3] {
    (at + p.as_dvec3()).to_array().map(f64::to_bits)
}

/// Edges used by exactly one triangle of a face mesh (its open boundary).
fn boundary_edges(at: DVec3, m: &FaceMesh) -> HashSet<([u64; 3], [u64; 3])> {
    let mut count: HashMap<([u64; 3], [u64; 3]), usize> = HashMap::new();
    for t in &m.triangles {
        for k in 0..3 {
            let (a, b) = (
                key(at, m.positions[t[k] as usize]),
                key(at, m.positions[t[(k + 1) % 3] as usize]),
            );
            *count
                .entry(if a < b { (a, b) } else { (b, a) })
                .or_default() += 1;
        }
    }
    count
        .into_iter()
        .filter(|(_, n)| *n == 1)
        .map(|(e, _)| e)
        .collect()
}

/// The six meshes close up: every boundary edge of one face is a boundary edge of
/// another face (the seams), for uniform and adaptive meshes, at odd capture points.
#[test]
fn the_six_meshes_meet_at_the_seams_without_gaps() {
    let set = cornell();
    for at in [DVec3::ZERO, DVec3::new(0.31, -0.47, 0.52)] {
        let caps = capture_all(&set, capture(at, 32, 2, 1));
        for mode in [
            MeshMode::Uniform { grid: 8 },
            MeshMode::Adaptive { tolerance: 0.01 },
            MeshMode::Adaptive { tolerance: 0.2 },
        ] {
            let (meshes, _) = mesh_all(&caps, mode, Discontinuity::Keep);
            let edges: Vec<_> = meshes.iter().map(|m| boundary_edges(at, m)).collect();
            // Each face's interior is closed: a boundary edge lies on the face border
            // (both ends on the same side of the face image, u or v = 0 or 1).
            for (m, ei) in meshes.iter().zip(&edges) {
                let uv: HashMap<[u64; 3], [f32; 2]> = m
                    .positions
                    .iter()
                    .zip(&m.uvs)
                    .map(|(p, uv)| (key(at, *p), *uv))
                    .collect();
                for (a, b) in ei {
                    let (ua, ub) = (uv[a], uv[b]);
                    assert!(
                        (0..2).any(|c| ua[c] == ub[c] && (ua[c] == 0.0 || ua[c] == 1.0)),
                        "{mode} at {at}: face {} has an open edge inside, {ua:?} to {ub:?}",
                        m.face.name()
                    );
                }
            }
            for (i, ei) in edges.iter().enumerate() {
                assert!(!ei.is_empty());
                for e in ei {
                    let others = edges
                        .iter()
                        .enumerate()
                        .filter(|(j, ej)| *j != i && ej.contains(e))
                        .count();
                    assert_eq!(
                        others,
                        1,
                        "{mode} at {at}: a border edge of face {} has no partner on the next face",
                        meshes[i].face.name()
                    );
                }
            }
        }
    }
}

/// A set whose one face sees depths from 1e-3 to 1e6, scaled as a whole.
fn extreme_set(dir: &std::path::Path, scale: f64, radiance: f64) -> Scene {
    load_yaml(
        &format!(
            "materials:\n  m: {{ diffuse: [0.5, 0.5, 0.5] }}\nobjects:\n  - shape: rectangle\n    material: m\n    transform: {{ scale: {near_size}, translate: [0, 0, {near}] }}\n  - shape: rectangle\n    material: m\n    emission: [{radiance}, {radiance}, {radiance}]\n    transform: {{ scale: {far_size}, translate: [0, 0, {far}] }}\n  - shape: cube\n    material: m\n    transform: {{ scale: {box}, translate: [{boxx}, 0, 0] }}\n",
            near_size = 2e-4 * scale,
            near = -1e-3 * scale,
            far_size = 1e6 * scale,
            far = -1e6 * scale,
            radiance = radiance,
            box = 0.5 * scale,
            boxx = 3.0 * scale,
        ),
        dir,
    )
}

/// Every vertex, projected back into its face image, lands within half a pixel of the
/// corner it was taken from, and the asset holds only finite values, at every scale.
#[test]
fn vertices_reproject_to_their_pixel_corner_at_every_scale() {
    let dir = temp_dir("facade_reproject");
    for (scale, offset) in [
        (1.0, DVec3::ZERO),
        (1e-3, DVec3::ZERO),
        (1e4, DVec3::ZERO),
        (1.0, DVec3::new(1e5, 0.0, -1e5)),
    ] {
        let set = extreme_set(&dir, scale, 1e6);
        let mut set = set;
        for m in &mut set.meshes {
            for p in &mut m.positions {
                *p += offset;
            }
        }
        let at = offset;
        let caps = capture_all(&set, capture(at, 32, 2, 1));
        let range = bake::depth_range(&caps).unwrap();
        assert!(
            range[0] < 2e-3 * scale && range[1] > 9e5 * scale,
            "depth range {range:?} at scale {scale}"
        );
        for mode in [
            MeshMode::Uniform { grid: 16 },
            MeshMode::Adaptive { tolerance: 0.01 },
        ] {
            for disc in [Discontinuity::Keep, Discontinuity::Cut] {
                let (meshes, _) = mesh_all(&caps, mode, disc);
                for m in &meshes {
                    for (p, [u, v]) in m.positions.iter().zip(&m.uvs) {
                        assert!(p.is_finite());
                        let (x, y, z) = cubemap::project(m.face, p.as_dvec3(), 32)
                            .expect("a vertex behind its face");
                        assert!(z > 0.0 && z.is_finite());
                        let (ex, ey) = (x - *u as f64 * 32.0, y - *v as f64 * 32.0);
                        assert!(
                            ex.abs() < 0.5 && ey.abs() < 0.5,
                            "scale {scale}: vertex off by ({ex}, {ey}) px on face {}",
                            m.face.name()
                        );
                    }
                }
            }
        }
    }
}

#[test]
fn extreme_captures_give_valid_assets() {
    let dir = temp_dir("facade_extremes");
    let settings = |at: DVec3| BakeSettings {
        facade: FacadeSettings {
            capture: capture(at, 16, 1, 2),
            mesh: MeshSettings {
                mode: MeshMode::Adaptive { tolerance: 0.01 },
                discontinuity: Discontinuity::Cut,
                sky_distance: None,
            },
        },
        threads: 0,
    };
    let empty = load_yaml("materials:\n  m: { diffuse: [0.5, 0.5, 0.5] }\n", &dir);
    let cube = load_yaml(
        "materials:\n  m: { diffuse: [0.5, 0.5, 0.5] }\nobjects:\n  - { shape: cube, material: m, emission: [1, 2, 3] }\n",
        &dir,
    );
    let cases: Vec<(&str, Scene, DVec3)> = vec![
        ("all sky", empty, DVec3::ZERO),
        (
            "inside a closed object",
            cube.clone(),
            DVec3::new(0.2, 0.1, 0.0),
        ),
        ("touching a surface", cube, DVec3::new(1.0, 0.3, 0.2)),
        (
            "1e-3 to 1e6 with radiance 1e6",
            extreme_set(&dir, 1.0, 1e6),
            DVec3::ZERO,
        ),
    ];
    for (what, set, at) in cases {
        let out = dir.join(what.replace(' ', "_"));
        let manifest = bake::bake(&set, &settings(at), &out, &|_, _, _| {})
            .unwrap_or_else(|e| panic!("{what}: {e}"))
            .manifest;
        let a = asset::read_asset(&out).unwrap_or_else(|e| panic!("{what}: {e}"));
        assert_eq!(
            (a.meshes.len(), a.radiance.len()),
            (6, 6),
            "{what}: a mesh and an image per face"
        );
        assert!(
            manifest.sky_distance.is_finite() && manifest.sky_distance > 0.0,
            "{what}"
        );
        for m in &a.meshes {
            assert!(m.positions.iter().all(|p| p.is_finite()), "{what}");
        }
        for img in &a.radiance {
            assert!(
                img.iter().all(|c| c.is_finite()),
                "{what}: non-finite radiance"
            );
        }
        if what == "all sky" {
            assert!(manifest.depth_range.is_none());
            // One quadtree leaf per face, fanned over the 4 R border vertices.
            assert!(
                a.meshes.iter().all(|m| m.triangles.len() == 4 * 16),
                "an all-sky face is one leaf"
            );
        }
        if what.starts_with("1e-3") {
            let brightest = a
                .radiance
                .iter()
                .flatten()
                .map(|c| c.max_element())
                .fold(0f32, f32::max);
            assert!(
                brightest > 5e5,
                "radiance 1e6 must survive the bake (found {brightest})"
            );
        }
    }
}

#[test]
fn adaptive_meshes_need_several_times_fewer_triangles_at_the_same_depth_error() {
    let set = cornell();
    let caps = capture_all(&set, capture(DVec3::ZERO, 128, 1, 1));
    let (adaptive, sky) = mesh_all(
        &caps,
        MeshMode::Adaptive { tolerance: 0.002 },
        Discontinuity::Keep,
    );
    let error = |ms: &[FaceMesh]| {
        ms.iter()
            .zip(&caps)
            .map(|(m, c)| mesh::depth_error(m, c, sky).max_relative)
            .fold(0.0, f64::max)
    };
    let tris = |ms: &[FaceMesh]| ms.iter().map(|m| m.triangles.len()).sum::<usize>();
    let e_adaptive = error(&adaptive);
    // The coarsest uniform grid that is at least as accurate.
    let mut best = None;
    for g in [1, 2, 4, 8, 16, 32, 64, 128] {
        let (u, _) = mesh_all(&caps, MeshMode::Uniform { grid: g }, Discontinuity::Keep);
        if error(&u) <= e_adaptive {
            best = Some((g, tris(&u)));
            break;
        }
    }
    let (g, n_uniform) = best.unwrap();
    let n_adaptive = tris(&adaptive);
    eprintln!(
        "max depth error {e_adaptive:.2e}: adaptive {n_adaptive} triangles, uniform:{g} {n_uniform} triangles"
    );
    assert!(
        n_uniform as f64 >= 3.0 * n_adaptive as f64,
        "adaptive {n_adaptive} vs uniform {n_uniform} triangles"
    );
}

#[test]
fn the_usd_file_passes_usd_validation() {
    let dir = temp_dir("facade_usd");
    let s = BakeSettings {
        facade: FacadeSettings {
            capture: capture(DVec3::ZERO, 16, 1, 1),
            mesh: MeshSettings {
                mode: MeshMode::Adaptive { tolerance: 0.05 },
                discontinuity: Discontinuity::Keep,
                sky_distance: None,
            },
        },
        threads: 0,
    };
    bake::bake(&cornell(), &s, &dir.join("asset"), &|_, _, _| {}).unwrap();
    // (Needs python3 and `pip install usd-core`, which tests/setup.sh installs.)
    let out = Ran::of(
        std::process::Command::new("python3")
            .arg(repo().join("tests/tools/validate_usd.py"))
            .arg(dir.join("asset/facade.usda")),
    );
    assert!(
        out.code == Some(0) && out.stdout.contains(": valid ("),
        "USD validation failed:\n{}{}",
        out.stdout,
        out.stderr
    );
}

#[test]
fn a_corrupt_asset_is_refused() {
    let dir = temp_dir("facade_corrupt");
    let s = BakeSettings {
        facade: FacadeSettings {
            capture: capture(DVec3::ZERO, 8, 1, 1),
            mesh: MeshSettings {
                mode: MeshMode::Uniform { grid: 4 },
                discontinuity: Discontinuity::Keep,
                sky_distance: None,
            },
        },
        threads: 0,
    };
    let out = dir.join("asset");
    bake::bake(&cornell(), &s, &out, &|_, _, _| {}).unwrap();
    assert!(asset::read_asset(&out).is_ok());
    let mesh = out.join("facade.mesh");
    let mut bytes = std::fs::read(&mesh).unwrap();
    let n = bytes.len();
    bytes[n / 2] ^= 0x40;
    std::fs::write(&mesh, &bytes).unwrap();
    let err = asset::read_asset(&out)
        .err()
        .expect("a flipped bit must be detected")
        .to_string();
    assert!(
        err.contains("facade.mesh") && err.contains("SHA-256"),
        "{err}"
    );
    std::fs::write(&mesh, &bytes[..n - 7]).unwrap();
    assert!(asset::read_asset(&out).is_err());
}

/// The technique itself: a Facade baked at the Cornell box's centre lights a sphere there
/// nearly as the whole set does.
#[test]
fn a_facade_lights_the_foreground_like_the_set() {
    let dir = temp_dir("facade_lights");
    let s = BakeSettings {
        facade: FacadeSettings {
            capture: capture(DVec3::ZERO, 64, 2, 64),
            mesh: MeshSettings {
                mode: MeshMode::Adaptive { tolerance: 0.01 },
                discontinuity: Discontinuity::Keep,
                sky_distance: None,
            },
        },
        threads: 0,
    };
    bake::bake(&cornell(), &s, &dir.join("asset"), &|_, _, _| {}).unwrap();
    let camera = "cameras:\n  main: { position: [0, 0, 3.9], look_at: [0, 0, 0], fov: 12, resolution: [64, 64], near: 0.001, far: 100 }\n";
    let sphere =
        "  - { shape: sphere, subdivisions: 5, material: grey, transform: { scale: 0.2 } }\n";
    let with_facade = load_yaml(
        &format!(
            "materials:\n  grey: {{ diffuse: [0.8, 0.8, 0.8] }}\nobjects:\n{sphere}facade: {{ asset: asset, mode: lighting }}\n{camera}"
        ),
        &dir,
    );
    let full_text =
        std::fs::read_to_string(repo().join("examples/cornell-box/scene.yaml")).unwrap();
    let full_text = full_text
        .replacen(
            "materials:\n",
            "materials:\n  grey: { diffuse: [0.8, 0.8, 0.8] }\n",
            1,
        )
        .replacen("objects:\n", &format!("objects:\n{sphere}"), 1);
    let full_text = full_text[..full_text.find("cameras:").unwrap()].to_string() + camera;
    let full = load_yaml(&full_text, &dir);
    let (a, _) = render_scene(
        &with_facade,
        &RenderSettings {
            spp: Spp::new(256).unwrap(),
            ..Default::default()
        },
    );
    let (b, _) = render_scene(
        &full,
        &RenderSettings {
            spp: Spp::new(256).unwrap(),
            ..Default::default()
        },
    );
    // Alpha is coverage. In lighting mode the Facade is not seen: the only thing camera
    // rays hit is the sphere, whose outline is a disc of radius r / sqrt(d^2 - r^2) on the
    // image plane (r = 0.2, d = 3.9), the image plane spanning tan(6 deg) per half-frame.
    let (r, d, half_tan) = (0.2f64, 3.9f64, 6f64.to_radians().tan());
    let radius = r / (d * d - r * r).sqrt() / half_tan * 32.0;
    let mut covered = 0.0;
    for (i, p) in a.rgba.iter().enumerate() {
        let (x, y) = ((i % 64) as f64, (i / 64) as f64);
        covered += p[3] as f64;
        match disc_coverage(x, y, 32.0, radius) {
            Coverage::Inside => assert_eq!(p[3], 1.0, "pixel ({x}, {y}) is inside the sphere"),
            Coverage::Outside => assert_eq!(
                *p, [0.0; 4],
                "pixel ({x}, {y}) sees only the Facade, which lighting mode does not show"
            ),
            // 256 samples: a binomial fraction's standard deviation is at most 0.031.
            Coverage::Partial(want) => assert!(
                (p[3] as f64 - want).abs() < 0.15,
                "pixel ({x}, {y}) on the outline: alpha {} for coverage {want:.3}",
                p[3]
            ),
        }
    }
    let area = std::f64::consts::PI * radius * radius;
    assert!(
        (covered - area).abs() < 0.005 * area,
        "alpha sums to {covered:.1} pixels, the sphere covers {area:.1}"
    );
    // The whole set fills the frame: coverage 1 everywhere.
    assert!(
        b.rgba.iter().all(|p| p[3] == 1.0),
        "the set covers every pixel"
    );
    let mask: Vec<usize> = (0..a.rgba.len()).filter(|&i| a.rgba[i][3] == 1.0).collect();
    assert!(mask.len() > 500, "the sphere covers {} pixels", mask.len());
    let pick = |img: &facade::render::Image| {
        mask.iter()
            .map(|&i| [img.rgba[i][0], img.rgba[i][1], img.rgba[i][2]])
            .collect::<Vec<_>>()
    };
    let (fa, fb) = (mean_rgb(&pick(&a)), mean_rgb(&pick(&b)));
    eprintln!("sphere mean: Facade {fa:?}, full set {fb:?}");
    // The Facade can't show the sphere's own shadow on the set (it was baked without
    // the sphere), so a few percent brighter is expected, not more.
    assert_means_close("sphere", fa, fb, 0.08);
}

/// Each channel of the Facade's mean `facade` within `tolerance` (relative) of the full
/// set's `set`.
pub fn assert_means_close(what: &str, facade: [f64; 3], set: [f64; 3], tolerance: f64) {
    for c in 0..3 {
        let rel = (facade[c] - set[c]) / set[c];
        assert!(
            rel.abs() < tolerance,
            "{what}: channel {c}: Facade {} vs set {} ({:+.1}%)",
            facade[c],
            set[c],
            rel * 100.0
        );
    }
}

enum Coverage {
    Inside,
    Outside,
    Partial(f64),
}

/// How much of pixel (x, y) (its top-left corner) the disc of `radius` pixels centred at
/// (`centre`, `centre`) covers: wholly or not at all (with a margin of 0.01 pixel for the
/// sphere's tessellation), else the fraction of 32 x 32 points inside.
fn disc_coverage(x: f64, y: f64, centre: f64, radius: f64) -> Coverage {
    let (dx0, dx1) = (x - centre, x + 1.0 - centre);
    let (dy0, dy1) = (y - centre, y + 1.0 - centre);
    let far = dx0.abs().max(dx1.abs()).hypot(dy0.abs().max(dy1.abs()));
    let near_axis = |a0: f64, a1: f64| {
        if a0 <= 0.0 && a1 >= 0.0 {
            0.0
        } else {
            a0.abs().min(a1.abs())
        }
    };
    let near = near_axis(dx0, dx1).hypot(near_axis(dy0, dy1));
    if far < radius - 0.01 {
        return Coverage::Inside;
    }
    if near > radius + 0.01 {
        return Coverage::Outside;
    }
    let n = 32;
    let inside = (0..n * n)
        .filter(|k| {
            let px = dx0 + ((k % n) as f64 + 0.5) / n as f64;
            let py = dy0 + ((k / n) as f64 + 0.5) / n as f64;
            px.hypot(py) < radius
        })
        .count();
    Coverage::Partial(inside as f64 / (n * n) as f64)
}
