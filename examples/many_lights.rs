//! Noise of next-event estimation with many lights (issue 14, "an honest baseline"): the
//! procedural city at ~1.3e6 triangles with 1e2, 1e3, 1e4, 1e5 emitters, rendered from
//! its street camera with the light tree and with power sampling, alternating, at equal
//! spp and compared at equal time.
//!
//!     cargo run --release --example many_lights -- [--quick] [--triangles N]
//!         [--emitters 100,1000,...] [--spp N] [--width W] [--height H] [--out DIR]
//!
//! `--quick` stops at 1e4 emitters. Defaults: 1.3e6 triangles, 8 spp, 320 x 180.
//!
//! What it measures: each sampler renders twice, seeds A and B, alternating (tree A,
//! power A, tree B, power B) so that the machine's load falls on both alike. The noise is
//! relMSE = mean over pixels and channels of (a - b)^2 / 2 / (r^2 + 0.01), where a and b
//! are one sampler's two renders (so (a - b)^2 / 2 estimates one render's variance; both
//! samplers are unbiased, so variance is all their error) and r, the reference in the
//! denominator, is the mean of all four renders. Efficiency is 1 / (relMSE x core
//! seconds of one render): the ratio tree / power of it is the gain at equal time.

use facade::city::{City, CityParams};
use facade::render::{self, Prepared, RenderSettings};
use facade::scene::{LightSampler, Scene};
use facade::settings::Spp;
use std::path::PathBuf;

fn arg(name: &str) -> Option<String> {
    std::env::args().skip_while(|a| a != name).nth(1)
}

fn count(text: &str) -> u64 {
    text.parse::<f64>()
        .ok()
        .filter(|x| x.is_finite() && *x >= 1.0 && *x <= 1e9)
        .unwrap_or_else(|| panic!("{text}: expected a count from 1 to 1e9")) as u64
}

/// One sampler's two renders and what they cost.
struct Side {
    renders: Vec<Vec<[f32; 3]>>,
    core_seconds: Vec<f64>,
}

fn main() {
    let quick = std::env::args().any(|a| a == "--quick");
    let triangles = arg("--triangles").map_or(1_300_000, |t| count(&t));
    let emitters: Vec<u64> = match arg("--emitters") {
        Some(list) => list.split(',').map(count).collect(),
        None if quick => vec![100, 1_000, 10_000],
        None => vec![100, 1_000, 10_000, 100_000],
    };
    let spp = arg("--spp").map_or(8, |s| count(&s) as u32);
    let width = arg("--width").map_or(320, |s| count(&s) as u32);
    let height = arg("--height").map_or(180, |s| count(&s) as u32);
    let out = PathBuf::from(arg("--out").unwrap_or_else(|| {
        std::env::temp_dir()
            .join("many-lights")
            .display()
            .to_string()
    }));
    println!(
        "{:>7} {:>7} {:>4} {:>10} {:>10} {:>11} {:>10} {:>10} {:>10}",
        "lights",
        "sampler",
        "spp",
        "core_s",
        "relMSE",
        "efficiency",
        "ratio_spp",
        "ratio_time",
        "tree_KiB"
    );
    for &n in &emitters {
        let dir = out.join(format!("city-{n}"));
        let city = City::generate(CityParams {
            seed: 1,
            triangles,
            emitters: n,
        });
        city.write(&dir).expect("the city can be written");
        let mut scene = facade::scene::load_file(&dir.join("scene.yaml")).expect("the city loads");
        for c in &mut scene.cameras {
            c.width = width;
            c.height = height;
        }
        let scenes = [LightSampler::Tree, LightSampler::Power].map(|s| Scene {
            light_sampler: s,
            ..scene.clone()
        });
        let prepared: Vec<Prepared> = scenes
            .iter()
            .map(|s| Prepared::new(s, Some("street")).expect("the city has a street camera"))
            .collect();
        let tree_kib = prepared[0].lights.sampler_memory_bytes() as f64 / 1024.0;
        let tree_build = prepared[0].lights.tree_build_seconds();
        let mut sides: Vec<Side> = (0..2)
            .map(|_| Side {
                renders: Vec::new(),
                core_seconds: Vec::new(),
            })
            .collect();
        for seed in [1, 2] {
            for (side, p) in sides.iter_mut().zip(&prepared) {
                let settings = RenderSettings {
                    spp: Spp::new(spp).expect("spp > 0"),
                    seed,
                    ..Default::default()
                };
                let (img, stats) = render::render(p, &settings).expect("the city renders");
                side.renders
                    .push(img.rgba.iter().map(|p| [p[0], p[1], p[2]]).collect());
                side.core_seconds.push(stats.cpu_seconds);
            }
        }
        let pixels = sides[0].renders[0].len();
        let reference: Vec<[f64; 3]> = (0..pixels)
            .map(|i| {
                [0, 1, 2].map(|c| {
                    sides
                        .iter()
                        .flat_map(|s| &s.renders)
                        .map(|r| r[i][c] as f64)
                        .sum::<f64>()
                        / 4.0
                })
            })
            .collect();
        let rel_mse = |s: &Side| {
            let mut sum = 0.0;
            for (i, r) in reference.iter().enumerate() {
                for (c, rc) in r.iter().enumerate() {
                    let d = s.renders[0][i][c] as f64 - s.renders[1][i][c] as f64;
                    sum += d * d / 2.0 / (rc * rc + 0.01);
                }
            }
            sum / (3 * pixels) as f64
        };
        let figures: Vec<(f64, f64, f64)> = sides
            .iter()
            .map(|s| {
                let e = rel_mse(s);
                // Median of two is their mean; the two renders alternate with the other side's.
                let t = s.core_seconds.iter().sum::<f64>() / s.core_seconds.len() as f64;
                (e, t, 1.0 / (e * t))
            })
            .collect();
        for (k, name) in ["tree", "power"].iter().enumerate() {
            let (e, t, eff) = figures[k];
            let (ratio_spp, ratio_time, mib) = if k == 0 {
                (
                    format!("{:.4}", figures[0].0 / figures[1].0),
                    format!("{:.2}", figures[0].2 / figures[1].2),
                    format!("{tree_kib:.0}"),
                )
            } else {
                (String::new(), String::new(), String::new())
            };
            println!(
                "{n:>7} {name:>7} {spp:>4} {t:>10.2} {e:>10.5} {eff:>11.4} {ratio_spp:>10} {ratio_time:>10} {mib:>10}"
            );
        }
        println!(
            "# {n} emitters: {} emissive triangles, {} triangles; light tree built in {tree_build:.3} s, {tree_kib:.0} KiB",
            city.emitters * 2,
            city.triangles()
        );
    }
}
