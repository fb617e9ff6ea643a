//! Scenes whose answer is known in closed form (in the spirit of pbrt's integrators_test).

use crate::common::*;
use facade::exr_io::{self, ChannelSamples, OutChannel, Window};
use facade::render::{Image, RenderSettings};
use facade::settings::{MaxDepth, Spp};

const CAMERA_AT_Z4: &str = "
cameras:
  main:
    position: [0, 0, 4]
    look_at: [0, 0, 0]
    fov: 40
    resolution: [48, 48]
";

/// Pixels whose every sample hit the object.
fn covered(image: &Image) -> Vec<[f32; 3]> {
    image
        .rgba
        .iter()
        .filter(|p| p[3] == 1.0)
        .map(|p| [p[0], p[1], p[2]])
        .collect()
}

fn assert_close(got: [f64; 3], want: [f64; 3], rel: f64, what: &str) {
    for c in 0..3 {
        let err = (got[c] - want[c]).abs() / want[c].abs().max(1e-9);
        assert!(
            err < rel,
            "{what}: channel {c} = {} but the closed form gives {} ({:.3}% off)",
            got[c],
            want[c],
            err * 100.0
        );
    }
}

/// A convex diffuse object of albedo a under a uniform environment L is a * L wherever
/// it covers a pixel, at any max_depth >= 2 (it can't see itself).
#[test]
fn convex_object_under_uniform_environment_is_albedo_times_radiance() {
    let dir = temp_dir("furnace_convex");
    let scene = load_yaml(
        &format!(
            "materials:\n  grey: {{ diffuse: [0.5, 0.8, 0.2] }}\nobjects:\n  - shape: sphere\n    subdivisions: 3\n    material: grey\nenvironment: {{ constant: [1.0, 0.5, 2.0] }}\n{CAMERA_AT_Z4}"
        ),
        &dir,
    );
    let expected = [0.5 * 1.0, 0.8 * 0.5, 0.2 * 2.0];
    for max_depth in [2, 3, -1] {
        let (img, _) = render_scene(
            &scene,
            &RenderSettings {
                spp: Spp::new(64).unwrap(),
                max_depth: MaxDepth::from_mitsuba(max_depth).unwrap(),
                ..Default::default()
            },
        );
        let px = covered(&img);
        assert!(
            px.len() > 500,
            "the sphere should cover many pixels, covers {}",
            px.len()
        );
        assert_close(
            mean_rgb(&px),
            expected,
            0.005,
            &format!("mean over the sphere, max_depth {max_depth}"),
        );
        // Every pixel, not just the mean: the per-pixel noise at 64 spp is a few percent.
        for p in &px {
            for c in 0..3 {
                assert!(
                    (p[c] as f64 - expected[c]).abs() < 0.25 * expected[c],
                    "pixel {p:?} far from {expected:?}"
                );
            }
        }
        // Background pixels see the environment itself.
        let bg: Vec<[f32; 3]> = img
            .rgba
            .iter()
            .filter(|p| p[3] == 0.0)
            .map(|p| [p[0], p[1], p[2]])
            .collect();
        assert_close(mean_rgb(&bg), [1.0, 0.5, 2.0], 1e-6, "background");
    }
}

/// Inside a closed sphere whose walls have albedo a and emit Le, a path of D segments
/// gathers Le (1 + a + ... + a^(D-1)) = Le (1 - a^D) / (1 - a); unbounded, Le / (1 - a).
#[test]
fn inside_an_emitting_sphere_radiance_is_a_geometric_series() {
    let dir = temp_dir("furnace_inside");
    let scene = load_yaml(
        "materials:\n  wall: { diffuse: [0.5, 0.5, 0.5] }\nobjects:\n  - shape: sphere\n    subdivisions: 3\n    material: wall\n    emission: [1.0, 2.0, 0.5]\n    flip_normals: true\n    transform: { scale: 10 }\ncameras:\n  main: { position: [0, 0, 0], look_at: [0, 0, -1], fov: 60, resolution: [32, 32] }\n",
        &dir,
    );
    let le = [1.0, 2.0, 0.5];
    let a: f64 = 0.5;
    for (max_depth, factor) in [
        (1, 1.0),
        (2, 1.0 + a),
        (3, 1.0 + a + a * a),
        (-1, 1.0 / (1.0 - a)),
    ] {
        let (img, _) = render_scene(
            &scene,
            &RenderSettings {
                spp: Spp::new(64).unwrap(),
                max_depth: MaxDepth::from_mitsuba(max_depth).unwrap(),
                ..Default::default()
            },
        );
        let m = mean_rgb(&rgb_of(&img));
        let tol = if max_depth == 1 { 1e-6 } else { 0.005 };
        assert_close(
            m,
            le.map(|l| l * factor),
            tol,
            &format!("max_depth {max_depth}"),
        );
    }
}

/// The mean of `rgb` per channel and its standard error, taking pixels as independent
/// (each pixel's samples draw from their own random streams).
fn mean_and_standard_error(rgb: &[[f32; 3]]) -> ([f64; 3], [f64; 3]) {
    let n = rgb.len() as f64;
    let mean = mean_rgb(rgb);
    let mut se = [0f64; 3];
    for c in 0..3 {
        let var = rgb
            .iter()
            .map(|p| (p[c] as f64 - mean[c]).powi(2))
            .sum::<f64>()
            / (n - 1.0);
        se[c] = (var / n).sqrt();
    }
    (mean, se)
}

/// A closed room in which every surface has albedo a and emits Le (the walls, and a box
/// and a sphere standing in it: corners, shared edges, occluders) has L = Le / (1 - a)
/// everywhere, exactly: every ray meets a surface, and L = Le + a L. Each channel has its
/// own albedo (0.8, 0.5, 0.2), so Russian roulette (on the largest channel) weighs
/// channels differently. Next-event estimation samples the room's 344 emissive
/// triangles, with shadow rays, under both light samplers; MIS against the bounce that
/// finds the same light.
///
/// A bias of a few hundredths of a percent (green, blue; 0.15% in red) fails this. It is
/// one of the checks behind issue 12's answer (every mean a little below Mitsuba's is not
/// a bias of this renderer; docs/accuracy.md).
#[test]
fn closed_emitting_room_renders_its_closed_form() {
    let dir = temp_dir("furnace_room");
    let le = [1.0, 2.0, 0.5];
    let a = [0.8, 0.5, 0.2];
    let want: [f64; 3] = std::array::from_fn(|c| le[c] / (1.0 - a[c]));
    // The relative standard error each channel must reach, so that the test can see a
    // small bias at all: measured 3.3e-4, 5e-5 and 2.5e-5 with power sampling at 1024
    // spp (the high albedo of red makes its paths long); twice that with the tree at 256.
    for (sampler, spp, resolvable) in [
        ("power", 1024, [4e-4, 8e-5, 4e-5]),
        ("tree", 256, [8e-4, 1.6e-4, 8e-5]),
    ] {
        let scene = load_yaml(
            &format!(
                "materials:
  wall: {{ diffuse: {a:?} }}
light_sampler: {sampler}
objects:
  - shape: cube
    material: wall
    emission: {le:?}
    flip_normals: true
    transform: {{ scale: [4, 2.5, 3] }}
  - shape: cube
    material: wall
    emission: {le:?}
    transform:
      scale: [0.7, 1.2, 0.5]
      rotate: {{ axis: [0, 1, 0], degrees: 30 }}
      translate: [0.5, -1.3, -1]
  - shape: sphere
    subdivisions: 2
    material: wall
    emission: {le:?}
    transform: {{ scale: 0.6, translate: [-1.5, -1.9, -1.5] }}
cameras:
  main: {{ position: [0, 0, 2.5], look_at: [0, -1, -1], fov: 70, resolution: [64, 64] }}
"
            ),
            &dir,
        );
        let (img, stats) = render_scene(
            &scene,
            &RenderSettings {
                spp: Spp::new(spp).unwrap(),
                ..Default::default()
            },
        );
        assert_eq!(stats.nonfinite_samples_dropped, 0);
        let (mean, se) = mean_and_standard_error(&rgb_of(&img));
        for c in 0..3 {
            let off = mean[c] - want[c];
            eprintln!(
                "{sampler}, {spp} spp, channel {c}: {} against {} ({:+.4}%, {:+.2} standard errors)",
                mean[c],
                want[c],
                100.0 * off / want[c],
                off / se[c]
            );
            // The test must be able to see a small bias at all ...
            assert!(
                se[c] / want[c] < resolvable[c],
                "{sampler}: standard error {:.2e} of the mean is too large to resolve a bias",
                se[c] / want[c]
            );
            // ... and the mean must be the closed form's to noise (4.5 standard errors:
            // chance alone fails one of these six comparisons once in 25,000 seeds).
            assert!(
                off.abs() < 4.5 * se[c],
                "{sampler}: channel {c} = {} but the closed form gives {} ({:+.4}%, {:.1} standard errors)",
                mean[c],
                want[c],
                100.0 * off / want[c],
                off / se[c]
            );
        }
    }
}

/// Inside a sealed room under a bright sky no light arrives: every pixel is black, for
/// any turn of the room. Two leaks were found this way (docs/accuracy.md): a direction
/// with a -0.0 component entered no BVH node and escaped (a constant sky's light sample
/// straight up; the 45-degree turn), and Moller-Trumbore let rays through the edge two
/// triangles share (the other turns).
#[test]
fn a_sealed_room_under_a_sky_is_black() {
    let dir = temp_dir("sealed_room");
    for (axis, degrees) in [([0, 1, 0], 45), ([1, 2, 3], 37), ([3, -1, 2], 61)] {
        let scene = load_yaml(
            &format!(
                "materials:
  wall: {{ diffuse: [0.8, 0.8, 0.8] }}
environment:
  constant: [1.0, 1.0, 1.0]
objects:
  - shape: cube
    material: wall
    flip_normals: true
    transform: {{ scale: [4, 2.5, 3], rotate: {{ axis: {axis:?}, degrees: {degrees} }} }}
  - shape: cube
    material: wall
    transform: {{ scale: 0.5, translate: [0.5, -1.0, -1.0] }}
cameras:
  main: {{ position: [0, 0, 2.0], look_at: [0, -1, -1], fov: 70, resolution: [64, 64] }}
"
            ),
            &dir,
        );
        let (img, stats) = render_scene(
            &scene,
            &RenderSettings {
                spp: Spp::new(256).unwrap(),
                ..Default::default()
            },
        );
        assert!(stats.shadow_rays > 1_000_000, "the sky is sampled");
        let lit: Vec<[f32; 3]> = rgb_of(&img)
            .into_iter()
            .filter(|p| p.iter().any(|&c| c != 0.0))
            .collect();
        assert!(
            lit.is_empty(),
            "{degrees} degrees about {axis:?}: light got in at {lit:?}"
        );
    }
}

/// An emitter seen directly renders exactly its radiance; its back side is black.
#[test]
fn emitter_seen_directly_renders_its_radiance() {
    let dir = temp_dir("emitter_direct");
    let yaml = |degrees: f64| {
        format!(
            "objects:\n  - shape: rectangle\n    emission: [3.0, 2.0, 0.25]\n    transform: {{ rotate: {{ axis: [0, 1, 0], degrees: {degrees} }} }}\n{CAMERA_AT_Z4}"
        )
    };
    for max_depth in [1, -1] {
        let (img, _) = render_scene(
            &load_yaml(&yaml(0.0), &dir),
            &RenderSettings {
                spp: Spp::new(8).unwrap(),
                max_depth: MaxDepth::from_mitsuba(max_depth).unwrap(),
                ..Default::default()
            },
        );
        let px = covered(&img);
        assert!(!px.is_empty());
        for p in px {
            assert_eq!(p, [3.0, 2.0, 0.25]);
        }
    }
    let (back, _) = render_scene(
        &load_yaml(&yaml(180.0), &dir),
        &RenderSettings {
            spp: Spp::new(8).unwrap(),
            ..Default::default()
        },
    );
    assert!(back.rgba.iter().filter(|p| p[3] == 1.0).count() > 0);
    assert!(
        back.rgba
            .iter()
            .all(|p| p[0] == 0.0 && p[1] == 0.0 && p[2] == 0.0)
    );
}

/// A Lambertian plane lit by a sun of irradiance E at angle theta: L = a E cos(theta) / pi.
#[test]
fn sun_irradiance_on_a_diffuse_plane() {
    let dir = temp_dir("sun_plane");
    let scene = load_yaml(
        &format!(
            "materials:\n  m: {{ diffuse: [0.8, 0.5, 0.3] }}\nobjects:\n  - shape: rectangle\n    material: m\n    transform: {{ scale: 100 }}\nsun: {{ direction: [0, 1, 1.7320508075688772], irradiance: [2.0, 2.0, 4.0] }}\n{CAMERA_AT_Z4}"
        ),
        &dir,
    );
    let (img, _) = render_scene(
        &scene,
        &RenderSettings {
            spp: Spp::new(16).unwrap(),
            ..Default::default()
        },
    );
    let cos = (30f64).to_radians().cos(); // the sun is 30 degrees from the normal (+Z)
    let pi = std::f64::consts::PI;
    assert_close(
        mean_rgb(&covered(&img)),
        [
            0.8 * 2.0 * cos / pi,
            0.5 * 2.0 * cos / pi,
            0.3 * 4.0 * cos / pi,
        ],
        0.005,
        "sunlit plane",
    );
}

fn write_map(path: &std::path::Path, w: usize, h: usize, f: impl Fn(usize, usize) -> [f32; 3]) {
    let mut ch = [Vec::new(), Vec::new(), Vec::new()];
    for y in 0..h {
        for x in 0..w {
            let v = f(x, y);
            for c in 0..3 {
                ch[c].push(v[c]);
            }
        }
    }
    let [r, g, b] = ch;
    let out = |n: &str, v| OutChannel {
        name: n.into(),
        samples: ChannelSamples::F32(v),
    };
    exr_io::write(
        path,
        Window {
            x: 0,
            y: 0,
            width: w as u32,
            height: h as u32,
            full_width: w as u32,
            full_height: h as u32,
        },
        vec![out("R", r), out("G", g), out("B", b)],
    )
    .unwrap();
}

/// Mitsuba's lat-long convention and importance sampling of a sharply varying map: a sky
/// that is bright above the horizon and black below lights an upward plane with
/// irradiance pi L (radiance a L), and none when the map is turned upside down; the
/// column at u = 0.25 is the +X direction.
#[test]
fn environment_map_convention_and_sampling() {
    let dir = temp_dir("envmap");
    write_map(&dir.join("sky.exr"), 64, 32, |_, y| {
        if y < 16 { [1.0, 2.0, 0.5] } else { [0.0; 3] }
    });
    // A bright spot around u = 0.25 (x = 16 of 64) on the horizon.
    write_map(&dir.join("spot.exr"), 64, 32, |x, y| {
        if (14..18).contains(&x) && (14..18).contains(&y) {
            [50.0; 3]
        } else {
            [0.0; 3]
        }
    });
    let plane = |rot: &str, map: &str, normal_rot: &str| {
        format!(
            "materials:\n  m: {{ diffuse: [0.5, 0.5, 0.5] }}\nobjects:\n  - shape: rectangle\n    material: m\n    transform: {{ scale: 100, rotate: {normal_rot} }}\nenvironment:\n  map: {map}\n  transform: {{ rotate: {rot} }}\ncameras:\n  main: {{ position: [0, 0, 0], look_at: [0, -1, 0], up: [0, 0, -1], fov: 30, resolution: [16, 16], near: 0.001 }}\n"
        )
    };
    let up = "[{ axis: [1, 0, 0], degrees: -90 }]"; // rectangle normal +Z -> +Y
    let none = "[]";
    let flip = "[{ axis: [1, 0, 0], degrees: 180 }]";
    // The camera sits above the plane, looking down.
    let mk = |rot: &str, map: &str| {
        plane(rot, map, up).replace("position: [0, 0, 0]", "position: [0, 1, 0]")
    };
    let (img, _) = render_scene(
        &load_yaml(&mk(none, "sky.exr"), &dir),
        &RenderSettings {
            spp: Spp::new(64).unwrap(),
            max_depth: MaxDepth::from_mitsuba(2).unwrap(),
            ..Default::default()
        },
    );
    assert_close(
        mean_rgb(&covered(&img)),
        [0.5, 1.0, 0.25],
        0.01,
        "plane under the upper-hemisphere sky",
    );
    let (img, _) = render_scene(
        &load_yaml(&mk(flip, "sky.exr"), &dir),
        &RenderSettings {
            spp: Spp::new(16).unwrap(),
            max_depth: MaxDepth::from_mitsuba(2).unwrap(),
            ..Default::default()
        },
    );
    // Only the bilinear blend across the horizon row reaches above it, at grazing angles.
    let flipped = mean_rgb(&covered(&img));
    assert!(
        flipped[1] < 0.002,
        "an upside-down sky must not light an upward plane, got {flipped:?}"
    );

    // Facing +X vs -X under the spot at u = 0.25: a vertical plane (camera looking at it).
    let facing = |deg: f64| {
        format!(
            "materials:\n  m: {{ diffuse: [0.5, 0.5, 0.5] }}\nobjects:\n  - shape: rectangle\n    material: m\n    transform: {{ scale: 100, rotate: {{ axis: [0, 1, 0], degrees: {deg} }} }}\nenvironment: {{ map: spot.exr }}\ncameras:\n  main: {{ position: [{x}, 0, 0], look_at: [0, 0, 0], fov: 30, resolution: [16, 16] }}\n",
            x = if deg > 0.0 { 1.0 } else { -1.0 }
        )
    };
    let (px, _) = render_scene(
        &load_yaml(&facing(90.0), &dir),
        &RenderSettings {
            spp: Spp::new(64).unwrap(),
            max_depth: MaxDepth::from_mitsuba(2).unwrap(),
            ..Default::default()
        },
    );
    let (nx, _) = render_scene(
        &load_yaml(&facing(-90.0), &dir),
        &RenderSettings {
            spp: Spp::new(64).unwrap(),
            max_depth: MaxDepth::from_mitsuba(2).unwrap(),
            ..Default::default()
        },
    );
    let (lp, ln) = (mean_rgb(&covered(&px))[0], mean_rgb(&covered(&nx))[0]);
    assert!(
        lp > 0.1 && ln == 0.0,
        "the spot at u = 0.25 must light the +X-facing plane ({lp}) and not the -X-facing one ({ln})"
    );
}
