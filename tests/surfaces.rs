//! What real sets need of a surface, each on a scene whose answer is known: albedo
//! textures (orientation, sRGB decoding), vertex normals as shading normals, opacity
//! masks (camera and shadow rays; exact at opacity 0 and 1; deterministic), and the
//! errors a bad texture gives.

use crate::common::*;
use facade::render::{Aovs, Rect, RenderSettings};
use facade::settings::{MaxDepth, Spp};
use std::path::Path;

/// A unit quad [-1, 1]^2 at z = 0 facing +Z, texture coordinates (0,0) at (-1,-1) to
/// (1,1) at (1,1), every vertex normal `normal`.
fn quad_obj(dir: &Path, name: &str, normal: [f64; 3]) {
    let [x, y, z] = normal;
    std::fs::write(
        dir.join(name),
        format!(
            "v -1 -1 0\nv 1 -1 0\nv 1 1 0\nv -1 1 0\nvt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\nvn {x} {y} {z}\n\
             f 1/1/1 2/2/1 3/3/1\nf 1/1/1 3/3/1 4/4/1\n"
        ),
    )
    .unwrap();
}

/// A PNG of `width` x `height` RGBA pixels, row 0 at the top.
fn png(dir: &Path, name: &str, width: u32, height: u32, rgba: Vec<u8>) {
    image::RgbaImage::from_raw(width, height, rgba)
        .unwrap()
        .save(dir.join(name))
        .unwrap();
}

fn srgb_to_linear(c: u8) -> f64 {
    let c = c as f64 / 255.0;
    if c <= 0.04045 {
        c / 12.92
    } else {
        ((c + 0.055) / 1.055).powf(2.4)
    }
}

/// The camera sees exactly the quad [-1, 1]^2 from z = 4 (square image, fov along x).
fn camera(res: u32) -> String {
    let fov = 2.0 * (1.0f64 / 4.0).atan().to_degrees();
    format!(
        "cameras:\n  main: {{ position: [0, 0, 4], look_at: [0, 0, 0], fov: {fov}, resolution: [{res}, {res}] }}\n"
    )
}

fn settings(spp: u32) -> RenderSettings {
    RenderSettings {
        spp: Spp::new(spp).unwrap(),
        seed: 3,
        ..Default::default()
    }
}

/// A 4 x 4 texture of four 2 x 2 blocks seen through a 64 x 64 image: around the centre
/// of each quadrant the bilinear lookup reads one block, sRGB-decoded; OBJ's v grows
/// upwards and the image's row 0 is its top (Mitsuba's convention).
#[test]
fn albedo_textures_are_srgb_decoded_and_oriented_as_mitsuba() {
    let dir = temp_dir("texture_orientation");
    quad_obj(&dir, "quad.obj", [0.0, 0.0, 1.0]);
    let texels: [[u8; 4]; 4] = [
        [255, 0, 0, 255],
        [0, 128, 0, 255],
        [0, 0, 64, 255],
        [200, 200, 200, 255],
    ];
    let block = |x: usize, y: usize| texels[(y / 2) * 2 + x / 2];
    let pixels: Vec<u8> = (0..16).flat_map(|i| block(i % 4, i / 4)).collect();
    png(&dir, "t.png", 4, 4, pixels);
    let scene = load_yaml(
        &format!(
            "materials:\n  t: {{ texture: t.png }}\nobjects:\n  - {{ shape: obj, file: quad.obj, material: t }}\nenvironment: {{ constant: [1, 1, 1] }}\n{}",
            camera(64)
        ),
        &dir,
    );
    let (img, stats) = render_scene(
        &scene,
        &RenderSettings {
            aovs: Aovs {
                albedo: true,
                normal: false,
            },
            ..settings(4)
        },
    );
    let albedo = img.albedo.unwrap();
    // Image quadrants: top-left is texel 0 (row 0, left), bottom-right texel 3.
    for (k, (x, y)) in [(16, 16), (48, 16), (16, 48), (48, 48)]
        .into_iter()
        .enumerate()
    {
        let got = albedo[y * 64 + x];
        for c in 0..3 {
            let want = srgb_to_linear(texels[k][c]);
            assert!(
                (got[c] as f64 - want).abs() < 1e-5,
                "texel {k} channel {c}: {} vs {want}",
                got[c]
            );
        }
    }
    // The texture counts in the scene's memory: 16 RGB f32 texels.
    assert_eq!(stats.texture_memory_bytes, 16 * 12);
}

/// Under a sun straight above, a plane shaded with normals tilted by 60 degrees reflects
/// a E cos(60) / pi: the shading normal decides the cosine. The geometric normal still
/// decides the side: the plane seen from below is black (one-sided), and turning the
/// normals upside down changes nothing.
#[test]
fn vertex_normals_shade_and_the_geometric_normal_decides_the_side() {
    let dir = temp_dir("shading_normals");
    let tilt = 60f64.to_radians();
    let (albedo, e) = (0.5, 3.0);
    let mut means = Vec::new();
    for (name, n) in [
        ("flat.obj", [0.0, 0.0, 1.0]),
        ("tilted.obj", [tilt.sin(), 0.0, tilt.cos()]),
        ("tilted-down.obj", [-tilt.sin(), 0.0, -tilt.cos()]),
    ] {
        quad_obj(&dir, name, n);
        let scene = load_yaml(
            &format!(
                "materials:\n  m: {{ diffuse: [{albedo}, {albedo}, {albedo}] }}\nobjects:\n  - {{ shape: obj, file: {name}, material: m }}\nsun: {{ direction: [0, 0, 1], irradiance: [{e}, {e}, {e}] }}\n{}",
                camera(16)
            ),
            &dir,
        );
        let (img, _) = render_scene(
            &scene,
            &RenderSettings {
                max_depth: MaxDepth::from_mitsuba(2).unwrap(),
                ..settings(4)
            },
        );
        means.push(mean_rgb(&rgb_of(&img))[0]);
    }
    let flat = albedo * e / std::f64::consts::PI;
    assert!(
        (means[0] - flat).abs() < 1e-3 * flat,
        "flat: {} vs {flat}",
        means[0]
    );
    let tilted = flat * tilt.cos();
    for m in &means[1..] {
        assert!((m - tilted).abs() < 1e-3 * flat, "tilted: {m} vs {tilted}");
    }
    // From below (camera under the plane, looking up): the back of a one-sided surface.
    quad_obj(&dir, "below.obj", [0.0, 0.0, 1.0]);
    let scene = load_yaml(
        "materials:\n  m: { diffuse: [0.5, 0.5, 0.5] }\nobjects:\n  - { shape: obj, file: below.obj, material: m }\nsun: { direction: [0, 0, 1], irradiance: [3, 3, 3] }\ncameras:\n  main: { position: [0, 0, -4], look_at: [0, 0, 0], fov: 20, resolution: [8, 8] }\n",
        &dir,
    );
    let (img, _) = render_scene(&scene, &settings(4));
    assert_eq!(mean_rgb(&rgb_of(&img)), [0.0; 3]);
}

/// A full-frame card of uniform `opacity` (its PNG's alpha) in front of nothing, with a
/// constant sky: the alpha channel (coverage of camera rays) and the radiance tell how
/// many rays it stopped.
fn masked_card(dir: &Path, alpha: u8) -> facade::scene::Scene {
    quad_obj(dir, "card.obj", [0.0, 0.0, 1.0]);
    let name = format!("mask{alpha}.png");
    png(dir, &name, 2, 2, [[255, 255, 255, alpha]; 4].concat());
    load_yaml(
        &format!(
            "materials:\n  card: {{ diffuse: [0, 0, 0], mask: {name} }}\nobjects:\n  - {{ shape: obj, file: card.obj, material: card, transform: {{ scale: 1.5 }} }}\nenvironment: {{ constant: [1, 1, 1] }}\n{}",
            camera(32)
        ),
        dir,
    )
}

#[test]
fn a_mask_passes_camera_rays_with_probability_one_minus_its_opacity() {
    let dir = temp_dir("mask_camera");
    let spp = 16;
    // Opaque: every camera ray stops at the black card; transparent: none does, and the
    // sky is seen exactly.
    let (img, _) = render_scene(&masked_card(&dir, 255), &settings(spp));
    assert!(img.rgba.iter().all(|p| *p == [0.0, 0.0, 0.0, 1.0]));
    let (img, _) = render_scene(&masked_card(&dir, 0), &settings(spp));
    assert!(img.rgba.iter().all(|p| *p == [1.0, 1.0, 1.0, 0.0]));
    assert!(img.z.iter().all(|z| z.is_infinite()));
    // Half: about half the rays pass (32 x 32 x 16 samples: the fraction's standard
    // deviation is 0.004), and what passes sees the sky.
    let (img, _) = render_scene(&masked_card(&dir, 128), &settings(spp));
    let covered = img.rgba.iter().map(|p| p[3] as f64).sum::<f64>() / img.rgba.len() as f64;
    let want = 128.0 / 255.0;
    assert!(
        (covered - want).abs() < 0.02,
        "coverage {covered}, opacity {want}"
    );
    let sky = mean_rgb(&rgb_of(&img))[0];
    assert!((sky - (1.0 - want)).abs() < 0.02, "sky seen {sky}");
}

/// A sunlit floor under a masked card: shadow rays pass it as camera rays do, so the
/// floor receives (1 - opacity) of the sun, exactly at opacity 0 and 1.
#[test]
fn a_mask_passes_shadow_rays_with_probability_one_minus_its_opacity() {
    let dir = temp_dir("mask_shadow");
    quad_obj(&dir, "card.obj", [0.0, 0.0, 1.0]);
    let lit = 0.5 * 3.0 / std::f64::consts::PI;
    for alpha in [0u8, 255, 128] {
        let name = format!("mask{alpha}.png");
        png(&dir, &name, 2, 2, [[255, 255, 255, alpha]; 4].concat());
        // The camera looks down at the floor (z = -1) through nothing; the card hangs at
        // z = 0, wider than the view, between the floor and the sun.
        let scene = load_yaml(
            &format!(
                "materials:\n  floor: {{ diffuse: [0.5, 0.5, 0.5] }}\n  card: {{ diffuse: [0, 0, 0], mask: {name}, two_sided: true }}\n\
                 objects:\n  - {{ shape: rectangle, material: floor, transform: {{ scale: 4, translate: [0, 0, -1] }} }}\n\
                 \x20 - {{ shape: obj, file: card.obj, material: card, transform: {{ scale: 3 }} }}\n\
                 sun: {{ direction: [0, 0, 1], irradiance: [3, 3, 3] }}\n\
                 cameras:\n  main: {{ position: [0, 0, -0.5], look_at: [0, 0, -1], up: [0, 1, 0], fov: 60, resolution: [16, 16] }}\n"
            ),
            &dir,
        );
        let (img, _) = render_scene(
            &scene,
            &RenderSettings {
                max_depth: MaxDepth::from_mitsuba(2).unwrap(),
                ..settings(64)
            },
        );
        let got = mean_rgb(&rgb_of(&img))[0];
        let want = lit * (1.0 - alpha as f64 / 255.0);
        match alpha {
            // Opaque: nothing; clear: the sun's disk, whose cosine varies by 1e-5.
            255 => assert_eq!(got, 0.0, "opacity 1"),
            0 => assert!(
                (got - want).abs() < 1e-4 * lit,
                "opacity 0: {got} vs {want}"
            ),
            _ => assert!(
                (got - want).abs() < 0.03 * lit,
                "opacity {alpha}: {got} vs {want}"
            ),
        }
    }
}

/// Masked scenes stay bit-for-bit the same for any tile split and thread count: the
/// mask decisions are hashes of each ray's own stream.
#[test]
fn masked_renders_are_the_same_bits_for_any_tiles_and_threads() {
    let dir = temp_dir("mask_determinism");
    let scene = masked_card(&dir, 100);
    let full = |threads| {
        render_scene(
            &scene,
            &RenderSettings {
                threads,
                ..settings(4)
            },
        )
        .0
    };
    let (one, two) = (full(1), full(2));
    assert_eq!(one.rgba, two.rgba);
    let tile = Rect {
        x: 5,
        y: 7,
        width: 13,
        height: 9,
    };
    let (part, _) = render_scene(
        &scene,
        &RenderSettings {
            tile: Some(tile),
            threads: 2,
            ..settings(4)
        },
    );
    for y in 0..tile.height as usize {
        for x in 0..tile.width as usize {
            let full_px = one.rgba[(y + tile.y as usize) * 32 + x + tile.x as usize];
            assert_eq!(part.rgba[y * tile.width as usize + x], full_px);
        }
    }
}

/// A texture that can't be read or decoded, or is over `limits.texture_pixels`, is bad
/// input at its place in the scene file: exit code 2, the file, line and column.
#[test]
fn bad_textures_are_errors_at_their_place_in_the_scene_file() {
    let dir = temp_dir("texture_errors");
    quad_obj(&dir, "quad.obj", [0.0, 0.0, 1.0]);
    std::fs::write(dir.join("bad.png"), b"not a png").unwrap();
    png(&dir, "big.png", 20, 10, vec![0; 20 * 10 * 4]);
    image::RgbImage::from_raw(1, 1, vec![1, 2, 3])
        .unwrap()
        .save(dir.join("rgb.png"))
        .unwrap();
    for (material, says) in [
        ("{ texture: missing.png }", "cannot read it"),
        ("{ texture: bad.png }", "not a PNG or JPEG"),
        (
            "{ mask: rgb.png, diffuse: [1, 1, 1] }",
            "needs an alpha channel",
        ),
        (
            "{ texture: big.png }",
            "20x10 is 200 pixels; the limit is 100 (limits.texture_pixels)",
        ),
        (
            "{ diffuse: [1, 1, 1], texture: big.png }",
            "one of `diffuse` and `texture`",
        ),
    ] {
        let yaml = format!(
            "materials:\n  m: {material}\nobjects:\n  - {{ shape: obj, file: quad.obj, material: m }}\n{}",
            camera(8)
        );
        std::fs::write(dir.join("scene.yaml"), &yaml).unwrap();
        std::fs::write(dir.join("limits.yaml"), "limits: { texture_pixels: 100 }\n").unwrap();
        let ran = Ran::of(
            facade_command(
                &dir,
                &["render", "scene.yaml", "--spp", "1", "--out", "o.exr"],
            )
            .env("FACADE_CONFIG", dir.join("limits.yaml")),
        )
        .exits(2);
        // The value at fault: the texture's file name, or `diffuse` for the conflict.
        let value = if says.contains("one of") {
            "[1, 1, 1]"
        } else {
            material
                .split(": ")
                .nth(1)
                .unwrap()
                .split([' ', ','])
                .next()
                .unwrap()
        };
        let column = yaml.lines().nth(1).unwrap().find(value).unwrap() + 1;
        let at = format!("scene.yaml:2:{column}: ");
        assert!(
            ran.stderr.contains(&at) && ran.stderr.contains(says),
            "{material}: expected `{at}` and `{says}` in:\n{}",
            ran.stderr
        );
        assert!(!dir.join("o.exr").exists());
    }
    // A textured material on an object without texture coordinates.
    let yaml = format!(
        "materials:\n  m: {{ texture: big.png }}\nobjects:\n  - {{ shape: cube, material: m }}\n{}",
        camera(8)
    );
    std::fs::write(dir.join("scene.yaml"), &yaml).unwrap();
    let ran = facade_exits(
        &dir,
        &["render", "scene.yaml", "--spp", "1", "--out", "o.exr"],
        2,
    );
    assert!(
        ran.stderr.contains("no texture coordinates"),
        "{}",
        ran.stderr
    );
}
