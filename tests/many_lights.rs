//! The many-light sampler (issue 14): the light tree is unbiased (it agrees with power
//! sampling, an independent estimator, within the noise both have), and it is the better
//! estimator where it should be (many lights spread wide, a camera that sees a few).

use crate::common::*;
use facade::render::RenderSettings;
use facade::scene::{LightSampler, Scene};
use facade::settings::{MaxDepth, Spp};
use std::fmt::Write as _;

/// A small deterministic stream for placing lights (splitmix64).
struct Stream(u64);

impl Stream {
    fn next(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
    }
}

fn with_sampler(scene: &Scene, s: LightSampler) -> Scene {
    Scene {
        light_sampler: s,
        ..scene.clone()
    }
}

/// Renders of one scene with two seeds, `first` and the next: per-pixel RGB of each.
/// The two samplers are given different seeds, so their errors are independent.
fn two_seeds(scene: &Scene, first: u64, spp: u32, max_depth: i64) -> [Vec<[f32; 3]>; 2] {
    [first, first + 1].map(|seed| {
        let (img, _) = render_scene(
            scene,
            &RenderSettings {
                spp: Spp::new(spp).unwrap(),
                seed,
                max_depth: MaxDepth::from_mitsuba(max_depth).unwrap(),
                ..Default::default()
            },
        );
        rgb_of(&img)
    })
}

/// The mean image of two seeds, and an unbiased estimate of each of its pixels'
/// variance, (a - b)^2 / 4 (pixels are independent: each has its own random stream).
fn mean_and_variance(r: &[Vec<[f32; 3]>; 2]) -> (Vec<[f64; 3]>, Vec<[f64; 3]>) {
    r[0].iter()
        .zip(&r[1])
        .map(|(a, b)| {
            let m = [0, 1, 2].map(|c| 0.5 * (a[c] as f64 + b[c] as f64));
            let v = [0, 1, 2].map(|c| (a[c] as f64 - b[c] as f64).powi(2) / 4.0);
            (m, v)
        })
        .unzip()
}

/// A diffuse floor and sphere under 300 small emissive quads of varied power, colour,
/// size and orientation (a fifth face away from the floor), as in a many-light scene.
fn many_quads_yaml() -> String {
    let mut s = Stream(7);
    let mut y = String::from(
        "materials:\n  floor: { diffuse: [0.6, 0.55, 0.5] }\n  ball: { diffuse: [0.3, 0.5, 0.7] }\nobjects:\n  - shape: rectangle\n    material: floor\n    transform: { scale: 6, rotate: { axis: [1, 0, 0], degrees: -90 } }\n  - shape: sphere\n    subdivisions: 3\n    material: ball\n    transform: { scale: 0.8, translate: [0.5, 0.8, 0] }\n",
    );
    for k in 0..300 {
        let (x, h, z) = (
            10.0 * s.next() - 5.0,
            0.6 + 2.0 * s.next(),
            10.0 * s.next() - 5.0,
        );
        let size = 0.05 + 0.5 * s.next() * s.next();
        let tilt = if k % 5 == 0 { -90.0 } else { 90.0 } + 120.0 * s.next() - 60.0;
        let spin = 360.0 * s.next();
        let power = 0.2 + 10.0 * s.next().powi(3);
        let rgb = [s.next(), s.next(), s.next()].map(|c| power * (0.2 + c));
        let _ = writeln!(
            y,
            "  - shape: rectangle\n    emission: [{:.4}, {:.4}, {:.4}]\n    transform: {{ scale: {size:.4}, rotate: [{{ axis: [1, 0, 0], degrees: {tilt:.3} }}, {{ axis: [0, 1, 0], degrees: {spin:.3} }}], translate: [{x:.4}, {h:.4}, {z:.4}] }}",
            rgb[0], rgb[1], rgb[2]
        );
    }
    y + "cameras:\n  main: { position: [0, 7, 7], look_at: [0, 0, 0], fov: 55, resolution: [48, 36] }\n"
}

/// Tree and power sampling agree: in the image mean per channel within 4 standard
/// errors, and block by block at the level their noise explains. A pmf the tree
/// misreports to MIS, or a light it can never pick, shows as a difference both ways.
#[test]
fn tree_agrees_with_power_sampling() {
    let dir = temp_dir("many_lights_agree");
    let scene = load_yaml(&many_quads_yaml(), &dir);
    assert_eq!(
        scene.light_sampler,
        LightSampler::Power,
        "power is the default"
    );
    let (w, h) = (48, 36);
    let [tree, power] = [(LightSampler::Tree, 11), (LightSampler::Power, 21)]
        .map(|(s, seed)| mean_and_variance(&two_seeds(&with_sampler(&scene, s), seed, 512, -1)));
    let n = (w * h) as f64;
    for c in 0..3 {
        let mean =
            |img: &(Vec<[f64; 3]>, Vec<[f64; 3]>)| img.0.iter().map(|p| p[c]).sum::<f64>() / n;
        let var = |img: &(Vec<[f64; 3]>, Vec<[f64; 3]>)| {
            img.1.iter().map(|p| p[c]).sum::<f64>() / (n * n)
        };
        let (mt, mp) = (mean(&tree), mean(&power));
        let se = (var(&tree) + var(&power)).sqrt();
        eprintln!(
            "channel {c}: tree {mt:.5} power {mp:.5} se {se:.2e} z {:.2}",
            (mt - mp) / se
        );
        assert!(mt > 0.01, "channel {c}: the scene is lit ({mt})");
        assert!(
            (mt - mp).abs() < 4.0 * se,
            "channel {c}: tree {mt} power {mp}, standard error {se}"
        );
    }
    // 4x4 blocks: the blocks' squared differences against what the noise gives them.
    let block = 4;
    let blocks = |img: &Vec<[f64; 3]>, scale: f64| {
        let f: Vec<[f32; 3]> = img.iter().map(|p| p.map(|v| v as f32)).collect();
        block_average(&f, w, h, block)
            .into_iter()
            .map(|p| p.map(|v| v * scale))
            .collect::<Vec<_>>()
    };
    let (bt, bp) = (blocks(&tree.0, 1.0), blocks(&power.0, 1.0));
    // A block mean's variance is the sum of its pixels' over block^2 squared.
    let per_block = 1.0 / (block * block) as f64;
    let (vt, vp) = (blocks(&tree.1, per_block), blocks(&power.1, per_block));
    let mut observed = 0.0;
    let mut explained = 0.0;
    for k in 0..bt.len() {
        for c in 0..3 {
            let r = bp[k][c] * bp[k][c] + 0.01;
            observed += (bt[k][c] - bp[k][c]).powi(2) / r;
            explained += (vt[k][c] + vp[k][c]) / r;
        }
    }
    eprintln!("block relMSE {observed:.4e}, explained by noise {explained:.4e}");
    assert!(
        observed < 1.6 * explained,
        "block relMSE {observed} against {explained} explained by noise"
    );
}

/// Lamps on a 10 m grid over 400 m x 400 m, a camera that sees a few: at equal spp the
/// tree's noise (relMSE, from two independent renders per sampler) is under 0.3 times that
/// of power sampling's, which spends almost every shadow ray on lamps streets away.
#[test]
fn tree_is_less_noisy_where_lights_are_spread() {
    let dir = temp_dir("many_lights_spread");
    let mut y = String::from(
        "materials:\n  ground: { diffuse: [0.5, 0.5, 0.5] }\nobjects:\n  - shape: rectangle\n    material: ground\n    transform: { scale: 220, rotate: { axis: [1, 0, 0], degrees: -90 } }\n",
    );
    for i in -20..20 {
        for j in -20..20 {
            let _ = writeln!(
                y,
                "  - shape: rectangle\n    emission: [40, 32, 20]\n    transform: {{ scale: 0.3, rotate: {{ axis: [1, 0, 0], degrees: 90 }}, translate: [{}, 4, {}] }}",
                10 * i + 5,
                10 * j + 5
            );
        }
    }
    y += "cameras:\n  main: { position: [0, 6, 6], look_at: [0, 0, 0], fov: 50, resolution: [40, 30] }\n";
    let scene = load_yaml(&y, &dir);
    let renders = [(LightSampler::Tree, 11), (LightSampler::Power, 21)]
        .map(|(s, seed)| two_seeds(&with_sampler(&scene, s), seed, 16, 3));
    // The reference for the relative error: all four renders' mean.
    let reference: Vec<[f64; 3]> = (0..renders[0][0].len())
        .map(|i| {
            [0, 1, 2].map(|c| {
                renders
                    .iter()
                    .flatten()
                    .map(|r| r[i][c] as f64)
                    .sum::<f64>()
                    / 4.0
            })
        })
        .collect();
    let noise = |r: &[Vec<[f32; 3]>; 2]| {
        let mut s = 0.0;
        for (i, refp) in reference.iter().enumerate() {
            for c in 0..3 {
                // (a - b)^2 / 2 estimates one render's variance.
                s += (r[0][i][c] as f64 - r[1][i][c] as f64).powi(2)
                    / 2.0
                    / (refp[c] * refp[c] + 0.01);
            }
        }
        s / (3 * reference.len()) as f64
    };
    let (tree, power) = (noise(&renders[0]), noise(&renders[1]));
    eprintln!("relMSE at 16 spp: tree {tree:.4e}, power {power:.4e}");
    assert!(power > 0.0);
    assert!(
        tree < 0.3 * power,
        "relMSE at 16 spp: tree {tree}, power {power} (ratio {})",
        tree / power
    );
}

/// `light_sampler` takes `tree` or `power`; anything else is the file's fault at its
/// place (exit code 2), and the command line's `--light-sampler` overrides the file.
#[test]
fn light_sampler_key_is_checked() {
    let dir = temp_dir("many_lights_key");
    let scene = "objects:\n  - shape: rectangle\n    emission: [1, 1, 1]\ncameras:\n  main: { position: [0, 0, 4], look_at: [0, 0, 0], fov: 40, resolution: [4, 4] }\n";
    let power = load_yaml(&format!("light_sampler: power\n{scene}"), &dir);
    assert_eq!(power.light_sampler, LightSampler::Power);
    std::fs::write(
        dir.join("bad.yaml"),
        format!("{scene}light_sampler: brightest\n"),
    )
    .unwrap();
    let r = facade_exits(
        &dir,
        &["render", "bad.yaml", "--spp", "1", "--out", "o.exr"],
        2,
    );
    assert!(
        r.stderr.contains("bad.yaml:6:") && r.stderr.contains("tree"),
        "{}",
        r.stderr
    );
    std::fs::write(dir.join("good.yaml"), scene).unwrap();
    for s in ["tree", "power"] {
        facade_ok(
            &dir,
            &[
                "render",
                "good.yaml",
                "--spp",
                "1",
                "--out",
                "o.exr",
                "--light-sampler",
                s,
            ],
        );
    }
}
