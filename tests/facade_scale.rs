//! The Facade builder across scales (issue 14, "Extremes"): the same set at any scale and
//! distance from the origin gives the same mesh, and a 10 km city with 1 cm details, seen
//! from 1 m off a wall, bakes finite and accurate.

use crate::common::*;
use crate::facade::capture_all;
use facade::asset::{self, FaceCapture, FaceMesh};
use facade::city::{City, CityParams};
use facade::cubemap::{self, Face};
use facade::facade::bake::{self, BakeSettings};
use facade::facade::mesh;
use facade::render::RenderSettings;
use facade::scene::Scene;
use facade::settings::{
    CaptureSettings, Discontinuity, FacadeSettings, MaxDepth, MeshMode, MeshSettings, Spp,
};
use glam::DVec3;
use std::path::Path;

fn bake_settings(at: DVec3, resolution: u32, spp: u32, tolerance: f64) -> BakeSettings {
    BakeSettings {
        facade: FacadeSettings {
            capture: CaptureSettings {
                at,
                resolution,
                tiles: 2,
                spp: Spp::new(spp).unwrap(),
                seed: 5,
                max_depth: MaxDepth::Unbounded,
            },
            mesh: MeshSettings {
                mode: MeshMode::Adaptive { tolerance },
                discontinuity: Discontinuity::Keep,
                sky_distance: None,
            },
        },
        threads: 0,
    }
}

/// The Cornell box with every position mapped by p -> p * scale + offset.
fn cornell_at(scale: f64, offset: DVec3) -> Scene {
    let mut s = facade::scene::load_file(&cornell_yaml()).unwrap();
    for m in &mut s.meshes {
        for p in &mut m.positions {
            *p = *p * scale + offset;
        }
    }
    s
}

/// What meshing one capture point gave, summed over the six faces.
#[derive(Debug, Clone, Copy)]
struct Figures {
    triangles: usize,
    edge_on: usize,
    /// `mesh::depth_error` against the capture's own corners: largest and mean.
    max_error: f64,
    mean_error: f64,
    /// Vertices (divided by the scale) more than 0.1% off the scale-1 capture's depth at
    /// their corner, and the mean relative miss over all vertices.
    misplaced: usize,
    mean_miss: f64,
}

/// Meshes `caps` (captured at `scale`) and measures the meshes, also against the scale-1
/// capture `reference` (None: this is it). The miss is measured on the vertices' own
/// positions (projected back into their face), not from the captured depths.
fn figures(
    caps: &[FaceCapture],
    ms: &MeshSettings,
    scale: f64,
    reference: Option<(&[FaceCapture], f64)>,
) -> (Figures, Vec<FaceMesh>) {
    let sky = bake::sky_distance(None, bake::depth_range(caps));
    let (mut f, mut meshes) = (
        Figures {
            triangles: 0,
            edge_on: 0,
            max_error: 0.0,
            mean_error: 0.0,
            misplaced: 0,
            mean_miss: 0.0,
        },
        Vec::new(),
    );
    let (mut vertices, mut miss) = (0usize, 0f64);
    for c in caps {
        let (m, stats) = mesh::mesh_face(c, ms, sky).unwrap();
        let e = mesh::depth_error(&m, c, sky);
        f.triangles += m.triangles.len();
        f.edge_on += stats.discontinuities;
        f.max_error = f.max_error.max(e.max_relative);
        f.mean_error += e.mean_relative / 6.0;
        let (ref_caps, ref_sky) = reference.unwrap_or((caps, sky));
        let r = &ref_caps[Face::ALL.iter().position(|f| *f == c.face).unwrap()];
        let res = c.resolution;
        for (p, [u, v]) in m.positions.iter().zip(&m.uvs) {
            let (i, j) = (
                (u * res as f32).round() as u32,
                (v * res as f32).round() as u32,
            );
            let (_, _, z) = cubemap::project(m.face, p.as_dvec3() / scale, res).unwrap();
            let want = corner(r, i, j) as f64;
            let want = if want.is_finite() { want } else { ref_sky };
            let rel = (z - want).abs() / want;
            vertices += 1;
            miss += rel;
            if rel > 1e-3 {
                f.misplaced += 1;
            }
        }
        meshes.push(m);
    }
    f.mean_miss = miss / vertices as f64;
    (f, meshes)
}

/// The depth captured at corner (i, j).
fn corner(c: &FaceCapture, i: u32, j: u32) -> f32 {
    c.corners[(j * (c.resolution + 1) + i) as usize]
}

/// The sphere (r 0.2) at the Cornell box's centre lit by the Facade in `asset`, the whole
/// mapped by p -> p * scale + offset: RGB and alpha.
fn facade_lit_sphere(
    dir: &Path,
    asset: &str,
    scale: f64,
    offset: DVec3,
    seed: u64,
) -> (Vec<[f32; 3]>, Vec<f32>) {
    let o = offset;
    let scene = load_yaml(
        &format!(
            "materials:\n  grey: {{ diffuse: [0.8, 0.8, 0.8] }}\nobjects:\n  - {{ shape: sphere, subdivisions: 5, material: grey, transform: {{ scale: {:?}, translate: [{:?}, {:?}, {:?}] }} }}\nfacade: {{ asset: {asset}, mode: lighting }}\ncameras:\n  main: {{ position: [{:?}, {:?}, {:?}], look_at: [{:?}, {:?}, {:?}], fov: 12, resolution: [48, 48], near: {:?}, far: {:?} }}\n",
            0.2 * scale,
            o.x,
            o.y,
            o.z,
            o.x,
            o.y,
            o.z + 3.9 * scale,
            o.x,
            o.y,
            o.z,
            1e-3 * scale,
            100.0 * scale,
        ),
        dir,
    );
    let (img, _) = render_scene(
        &scene,
        &RenderSettings {
            spp: Spp::new(64).unwrap(),
            seed,
            ..Default::default()
        },
    );
    (rgb_of(&img), img.rgba.iter().map(|p| p[3]).collect())
}

/// relMSE of `a` against `b` on the pixels `mask` keeps.
fn masked_rel_mse(a: &[[f32; 3]], b: &[[f32; 3]], mask: &[bool]) -> f64 {
    let pick = |x: &[[f32; 3]]| -> Vec<[f64; 3]> {
        x.iter()
            .zip(mask)
            .filter(|(_, m)| **m)
            .map(|(p, _)| p.map(|v| v as f64))
            .collect()
    };
    rel_mse(&pick(a), &pick(b))
}

/// The Cornell box baked at its centre (`--res 64 --tiles 2 --mesh adaptive:0.01`) at
/// scales and offsets that are not powers of two gives the mesh it gives at scale 1: the
/// same triangle and edge-on counts, the same depth error, its vertices where the scale-1
/// capture puts them, and a sphere lit by it renders as at scale 1. Before the fix
/// (`capture::corner_depth`), corner rays along the box's edges leaked through the
/// cracks between walls by one-ulp rounding: 8,438 triangles at scale 1, 9,878 to 11,028
/// at the others. Prints the table in docs/facade.md (`--nocapture`).
#[test]
fn the_cornell_box_meshes_the_same_at_every_scale() {
    let dir = temp_dir("facade_scale");
    let ms = MeshSettings {
        mode: MeshMode::Adaptive { tolerance: 0.01 },
        discontinuity: Discontinuity::Keep,
        sky_distance: None,
    };
    let base_caps = capture_all(
        &cornell_at(1.0, DVec3::ZERO),
        bake_settings(DVec3::ZERO, 64, 1, 0.01).facade.capture,
    );
    let base_sky = bake::sky_distance(None, bake::depth_range(&base_caps));
    let (base, _) = figures(&base_caps, &ms, 1.0, None);
    // The +X face sees only the green wall (x = 1) along three of its borders: row 0 runs
    // along the ceiling's edge, column 0 along the back wall's, column R along the wall's
    // open edge (the bottom row, and column R below 40, see the small box, whose top is
    // at y = -0.4). Every such corner is at depth 1.
    let px = &base_caps[0];
    for k in 0..=64 {
        for (i, j) in [(k, 0), (0, k), (64, k.min(40))] {
            let z = corner(px, i, j) as f64;
            assert!(
                (z - 1.0).abs() < 1e-4,
                "corner ({i}, {j}) of px is at depth {z}, not on the green wall at 1"
            );
        }
    }
    let (lit_base, alpha) = {
        bake::bake(
            &cornell_at(1.0, DVec3::ZERO),
            &bake_settings(DVec3::ZERO, 64, 16, 0.01),
            &dir.join("scale_1"),
            &|_, _, _| {},
        )
        .unwrap();
        facade_lit_sphere(&dir, "scale_1", 1.0, DVec3::ZERO, 3)
    };
    let mask: Vec<bool> = alpha.iter().map(|a| *a == 1.0).collect();
    let (lit_other_seed, _) = facade_lit_sphere(&dir, "scale_1", 1.0, DVec3::ZERO, 4);
    let noise = masked_rel_mse(&lit_other_seed, &lit_base, &mask);
    eprintln!(
        "| scale | offset | triangles | edge-on | max depth error | mean depth error | vertices off scale 1 (>0.1%) | mean miss | lit sphere relMSE vs scale 1 |"
    );
    let row = |scale: f64, offset: DVec3, f: &Figures, lit: f64| {
        eprintln!(
            "| {scale:e} | {offset} | {} | {} | {:.2e} | {:.2e} | {} | {:.1e} | {lit:.1e} |",
            f.triangles, f.edge_on, f.max_error, f.mean_error, f.misplaced, f.mean_miss
        )
    };
    row(1.0, DVec3::ZERO, &base, 0.0);
    let third = 1.0 / 3.0;
    for (scale, offset) in [
        (3.0, DVec3::ZERO),
        (1e-2, DVec3::ZERO),
        (1e2, DVec3::ZERO),
        (1e-4, DVec3::ZERO),
        (1e6, DVec3::ZERO),
        (0.7, DVec3::new(1e4 * third, -2718.28, 31415.9)),
    ] {
        let set = cornell_at(scale, offset);
        let caps = capture_all(&set, bake_settings(offset, 64, 1, 0.01).facade.capture);
        let (f, _) = figures(&caps, &ms, scale, Some((&base_caps, base_sky)));
        let name = format!("scale_{scale:e}");
        bake::bake(
            &set,
            &bake_settings(offset, 64, 16, 0.01),
            &dir.join(&name),
            &|_, _, _| {},
        )
        .unwrap();
        let (lit, _) = facade_lit_sphere(&dir, &name, scale, offset, 3);
        let lit_err = masked_rel_mse(&lit, &lit_base, &mask);
        row(scale, offset, &f, lit_err);
        assert_eq!(
            (f.triangles, f.edge_on),
            (base.triangles, base.edge_on),
            "scale {scale}, offset {offset}: triangles and edge-on triangles"
        );
        assert_eq!(f.misplaced, 0, "scale {scale}, offset {offset}");
        // The same mesh over depths that differ by f32 rounding (and by up to the lean, a
        // relative 3e-5, at the corners whose own ray leaked at one scale and not at the
        // other): the same error to within 1%.
        assert!(
            (f.max_error - base.max_error).abs() <= 1e-6 + 1e-2 * base.max_error
                && (f.mean_error - base.mean_error).abs() <= 1e-2 * base.mean_error,
            "scale {scale}, offset {offset}: depth error {:.3e} / {:.3e} vs {:.3e} / {:.3e}",
            f.max_error,
            f.mean_error,
            base.max_error,
            base.mean_error
        );
        // As the renderer's own scale test: the same seed takes the same paths wherever
        // rounding lets it, so a changed mesh (a share of the light moved) would show as
        // more than a hundredth of the seed-to-seed noise.
        assert!(
            lit_err < 0.01 * noise,
            "scale {scale}, offset {offset}: lit sphere relMSE {lit_err:.2e} vs noise {noise:.2e}"
        );
    }
    eprintln!("(lit sphere: seed-to-seed relMSE at 64 spp {noise:.1e})");
}

/// The city in `city_dir` scaled by `k`, with `extra` (objects named `near-*`, in metres,
/// not scaled) added to its object list.
fn city_set(city_dir: &Path, k: f64, extra: &str) -> Scene {
    let text = std::fs::read_to_string(city_dir.join("scene.yaml")).unwrap();
    let env = text.find("environment:").unwrap();
    let cameras = text.find("cameras:").unwrap();
    let text = format!("{}{extra}{}", &text[..env], &text[env..cameras]);
    let path = city_dir.join("set.yaml");
    std::fs::write(&path, text).unwrap();
    let mut set = facade::scene::load_file(&path).unwrap();
    for m in &mut set.meshes {
        if !m.name.starts_with("near-") {
            for p in &mut m.positions {
                *p *= k;
            }
        }
    }
    set
}

/// A city 10 km across, a wall 1 m from the capture point and 1 cm boxes 0.2 m from it,
/// the far end of the city in the same (+X) face as the wall: every captured value and
/// vertex is finite, vertices reproject to their pixel corners, the depths span 0.2 m
/// to 10 km, the mesh meets its tolerance, and a sphere at the capture point lit by the
/// Facade renders as the full set lights it.
#[test]
fn a_10_km_city_with_1_cm_details_bakes_finite_and_accurate() {
    let dir = temp_dir("facade_city_10km");
    let city = City::generate(CityParams {
        seed: 11,
        triangles: 50_000,
        emitters: 200,
    });
    let [ex, ez] = city.extent();
    let k = 1e4 / ex.max(ez);
    let city_dir = dir.join("city");
    city.write(&city_dir).unwrap();
    // In the street before the first row of blocks, 2 m up (positions in metres after
    // the city is scaled by k).
    let at = DVec3::new(-10.0 * k, 2.0, -10.0 * k);
    let p = |d: DVec3| at + d;
    let cube = |name: &str, c: DVec3, half: f64| {
        format!(
            "  - {{ name: near-{name}, shape: cube, material: walls, transform: {{ scale: {half:?}, translate: [{:?}, {:?}, {:?}] }} }}\n",
            c.x, c.y, c.z
        )
    };
    // The wall: a 6 m x 4 m slab whose face is 1 m from the capture point (to -Z), seen
    // edge-on in the +X face's left half; the rest of that face looks down the street to
    // the far end of the city. It glows (a lit shop front): the night city's own lights
    // are kilometres away, so it is what lights the foreground.
    let wall = p(DVec3::new(1.0, 0.0, -1.1));
    let mut extra = format!(
        "  - {{ name: near-wall, shape: cube, material: walls, emission: [3, 2.5, 2], transform: {{ scale: [3, 2, 0.1], translate: [{:?}, {:?}, {:?}] }} }}\n",
        wall.x, wall.y, wall.z
    );
    for (n, d) in [
        DVec3::new(0.2, -0.02, 0.03),
        DVec3::new(0.25, 0.04, -0.05),
        DVec3::new(0.3, 0.0, 0.1),
        DVec3::new(0.22, -0.1, -0.12),
    ]
    .into_iter()
    .enumerate()
    {
        extra += &cube(&format!("detail{n}"), p(d), 0.005);
    }
    let set = city_set(&city_dir, k, &extra);
    let far = set
        .meshes
        .iter()
        .flat_map(|m| m.positions.iter())
        .map(|q| (*q - at).length())
        .fold(0f64, f64::max);
    assert!(
        far > 1e4,
        "the set reaches {far:.0} m from the capture point"
    );
    eprintln!(
        "city: {} triangles, {} blocks, scaled x{k:.1} to {:.0} x {:.0} m",
        set.triangle_count(),
        city.blocks,
        ex * k,
        ez * k
    );
    let (res, tolerance) = (64, 0.01);
    let out = dir.join("asset");
    let baked = bake::bake(
        &set,
        &bake_settings(at, res, 4, tolerance),
        &out,
        &|_, _, _| {},
    )
    .unwrap();
    let m = &baked.manifest;
    let [near, farthest] = m.depth_range.unwrap();
    eprintln!(
        "baked in {:.1} s: {} triangles, depth range {near:.3e}..{farthest:.3e} m, sky at {:.3e}",
        baked.wall_seconds, m.triangles, m.sky_distance
    );
    for f in &m.faces {
        eprintln!(
            "  {}: {} triangles, {} edge-on, depth error max {:.2e} mean {:.2e}",
            f.face, f.triangles, f.discontinuities, f.max_depth_error, f.mean_depth_error
        );
    }
    assert!(
        near < 0.25 && farthest > 8e3,
        "depths {near}..{farthest}: the 1 cm boxes at 0.2 m and the city's far end"
    );
    // The +X face holds both ends: the wall's edge at 1 m and the street's far end.
    let a = asset::read_asset(&out).unwrap();
    let px = &a.meshes[0];
    let depths: Vec<f64> = px
        .positions
        .iter()
        .filter_map(|q| cubemap::project(Face::PX, q.as_dvec3(), res).map(|(_, _, z)| z))
        .filter(|z| *z < 0.5 * m.sky_distance)
        .collect();
    let (lo, hi) = depths.iter().fold((f64::INFINITY, 0f64), |(lo, hi), z| {
        (lo.min(*z), hi.max(*z))
    });
    assert!(lo < 1.2 && hi > 8e3, "the +X face spans {lo:.2}..{hi:.0} m");
    for f in &m.faces {
        // A leaf is kept when its diagonal split meets the tolerance; a fan over the
        // extra vertices on its edges can miss by a little more, never by much.
        assert!(
            f.max_depth_error <= 2.0 * tolerance,
            "face {}: depth error {}",
            f.face,
            f.max_depth_error
        );
    }
    for (mesh, img) in a.meshes.iter().zip(&a.radiance) {
        assert!(img.iter().all(|c| c.is_finite()), "face {}", mesh.face);
        for (q, [u, v]) in mesh.positions.iter().zip(&mesh.uvs) {
            assert!(q.is_finite());
            let (x, y, z) =
                cubemap::project(mesh.face, q.as_dvec3(), res).expect("a vertex behind its face");
            assert!(z > 0.0 && z.is_finite());
            let (ex, ey) = (x - *u as f64 * res as f64, y - *v as f64 * res as f64);
            assert!(
                ex.abs() < 0.5 && ey.abs() < 0.5,
                "vertex off its corner by ({ex}, {ey}) px on face {}",
                mesh.face
            );
        }
    }

    // A grey sphere (r 1 cm) at the capture point, seen from -X: lit by the whole set and
    // by the Facade (kept and cut discontinuities). (Lit by the glowing wall, not by a
    // daylight sky: with a constant environment over a large ground plane the full set
    // renders a sphere's direct light some 30% below the analytic value, while the Facade
    // matches it; docs/facade.md.)
    let radius = 0.01;
    let cam = p(DVec3::new(-12.0, 2.0, 1.0) * radius);
    let camera = format!(
        "cameras:\n  main: {{ position: [{:?}, {:?}, {:?}], look_at: [{:?}, {:?}, {:?}], fov: 12, resolution: [32, 32], near: 0.001, far: 100000 }}\n",
        cam.x, cam.y, cam.z, at.x, at.y, at.z
    );
    let sphere = format!(
        "  - {{ name: near-sphere, shape: sphere, subdivisions: 4, material: grey, transform: {{ scale: {radius:?}, translate: [{:?}, {:?}, {:?}] }} }}\n",
        at.x, at.y, at.z
    );
    let text = std::fs::read_to_string(city_dir.join("scene.yaml")).unwrap();
    let grey = "materials:\n  grey: { diffuse: [0.8, 0.8, 0.8] }\n";
    std::fs::write(
        city_dir.join("scene.yaml"),
        text.replacen("materials:\n", grey, 1),
    )
    .unwrap();
    let mut full = city_set(&city_dir, k, &(extra.clone() + &sphere));
    let cam_scene = load_yaml(
        &format!("materials:\n  m: {{ diffuse: [0.5, 0.5, 0.5] }}\n{camera}"),
        &dir,
    );
    full.cameras = cam_scene.cameras.clone();
    let spp = |seed| RenderSettings {
        spp: Spp::new(256).unwrap(),
        seed,
        ..Default::default()
    };
    let (fb, _) = render_scene(&full, &spp(1));
    let (fc, _) = render_scene(&full, &spp(2));
    let (rb, rc) = (rgb_of(&fb), rgb_of(&fc));
    let mut cut_settings = bake_settings(at, res, 4, tolerance);
    cut_settings.facade.mesh.discontinuity = Discontinuity::Cut;
    bake::bake(&set, &cut_settings, &dir.join("asset_cut"), &|_, _, _| {}).unwrap();
    for (name, asset_dir) in [("keep", "asset"), ("cut", "asset_cut")] {
        std::fs::write(
            dir.join("lit.yaml"),
            format!(
                "{grey}objects:\n{sphere}facade: {{ asset: {asset_dir}, mode: lighting }}\n{camera}"
            ),
        )
        .unwrap();
        let lit = facade::scene::load_file(&dir.join("lit.yaml")).unwrap();
        let (fa, _) = render_scene(&lit, &spp(1));
        let (fd, _) = render_scene(&lit, &spp(2));
        // In lighting mode camera rays see only the sphere (alpha 1); the full set fills
        // the frame.
        let mask: Vec<bool> = fa.rgba.iter().map(|q| q[3] == 1.0).collect();
        assert!(mask.iter().filter(|m| **m).count() > 300);
        let mean = |x: &[[f32; 3]]| {
            let v: Vec<[f32; 3]> = x
                .iter()
                .zip(&mask)
                .filter(|(_, m)| **m)
                .map(|(q, _)| *q)
                .collect();
            mean_rgb(&v)
        };
        let mb = mean(&rb);
        let noise = masked_rel_mse(&rc, &rb, &mask);
        let facade_noise = masked_rel_mse(&rgb_of(&fd), &rgb_of(&fa), &mask);
        assert!(
            fa.rgba.iter().all(|q| q.iter().all(|v| v.is_finite())),
            "a non-finite pixel"
        );
        let ra = rgb_of(&fa);
        let err = masked_rel_mse(&ra, &rb, &mask);
        let ma = mean(&ra);
        eprintln!(
            "sphere r {radius}, {name}: Facade {ma:.4?}, full set {mb:.4?}; relMSE {err:.2e}, seed-to-seed: set {noise:.2e}, Facade {facade_noise:.2e}"
        );
        crate::facade::assert_means_close(name, ma, mb, 0.08);
        if name == "cut" {
            // Seed-to-seed relMSE is twice a render's variance, so the two renders'
            // variances add up to the mean of the two seed-to-seed figures: 1.5 times
            // that (the estimate is itself noisy) plus a 5% bias per pixel (the sphere's
            // shadow on the set, which the Facade lacks). Measured: 1.1e-2 against 2.8e-2.
            let bound = 1.5 * (noise + facade_noise) / 2.0 + 0.05f64.powi(2);
            assert!(err < bound, "{name}: relMSE {err:.2e} vs bound {bound:.2e}");
        } else {
            // Rubber sheets from the 1 cm boxes at 0.2 m out to the city, seen from the
            // sphere's surface 1 cm off the capture point, cover part of its sky with their
            // stretched texture (measured: relMSE 0.16, the means within 6%): only a
            // Facade that lights the sphere wholly wrong fails this (one that lost half
            // its light measured 0.39).
            assert!(err < 0.25, "{name}: relMSE {err:.2e}");
        }
    }
}
