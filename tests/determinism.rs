//! Same inputs, same bits: whatever the tile split and the thread count.

use crate::common::*;
use facade::render::{Rect, RenderSettings};
use facade::settings::Spp;

fn cornell() -> facade::scene::Scene {
    facade::scene::load_file(&repo().join("examples/cornell-box/scene.yaml")).unwrap()
}

#[test]
fn tiles_reproduce_the_full_render_bit_for_bit_at_any_thread_count() {
    let scene = cornell();
    let base = RenderSettings {
        spp: Spp::new(4).unwrap(),
        seed: 9,
        ..Default::default()
    };
    let (full, _) = render_scene(
        &scene,
        &RenderSettings {
            threads: 1,
            ..base.clone()
        },
    );
    let (full2, _) = render_scene(
        &scene,
        &RenderSettings {
            threads: 2,
            ..base.clone()
        },
    );
    assert_eq!(full.rgba, full2.rgba);
    assert_eq!(
        full.z.iter().map(|z| z.to_bits()).collect::<Vec<_>>(),
        full2.z.iter().map(|z| z.to_bits()).collect::<Vec<_>>()
    );

    // Uneven tiles, including one-pixel-wide and edge ones.
    for (tile, threads) in [
        (
            Rect {
                x: 0,
                y: 0,
                width: 256,
                height: 1,
            },
            2,
        ),
        (
            Rect {
                x: 17,
                y: 33,
                width: 61,
                height: 45,
            },
            1,
        ),
        (
            Rect {
                x: 255,
                y: 100,
                width: 1,
                height: 156,
            },
            2,
        ),
        (
            Rect {
                x: 128,
                y: 128,
                width: 128,
                height: 128,
            },
            3,
        ),
    ] {
        let (part, stats) = render_scene(
            &scene,
            &RenderSettings {
                tile: Some(tile),
                threads,
                ..base.clone()
            },
        );
        assert_eq!(
            (
                part.window.x,
                part.window.y,
                part.window.width,
                part.window.height
            ),
            (tile.x, tile.y, tile.width, tile.height)
        );
        assert_eq!(stats.samples, (tile.width * tile.height * 4) as u64);
        for y in 0..tile.height {
            for x in 0..tile.width {
                let i = (y * tile.width + x) as usize;
                let j = ((tile.y + y) * 256 + tile.x + x) as usize;
                assert_eq!(
                    part.rgba[i],
                    full.rgba[j],
                    "pixel ({}, {}) differs in tile {tile:?}",
                    tile.x + x,
                    tile.y + y
                );
                assert_eq!(part.z[i].to_bits(), full.z[j].to_bits());
            }
        }
    }
}

#[test]
fn seeds_change_the_noise_and_nothing_else() {
    let scene = cornell();
    let (a, _) = render_scene(
        &scene,
        &RenderSettings {
            spp: Spp::new(2).unwrap(),
            seed: 1,
            ..Default::default()
        },
    );
    let (b, _) = render_scene(
        &scene,
        &RenderSettings {
            spp: Spp::new(2).unwrap(),
            seed: 2,
            ..Default::default()
        },
    );
    assert_ne!(a.rgba, b.rgba);
    assert_eq!(
        a.z, b.z,
        "depth comes from the pixel centre and must not depend on the seed"
    );
}

#[test]
fn the_same_command_writes_the_same_bytes() {
    let dir = temp_dir("same_bytes");
    let scene = cornell_yaml();
    let run = |threads: &str, out: &str| {
        facade_ok(
            &dir,
            &[
                "render",
                scene.to_str().unwrap(),
                "--spp",
                "2",
                "--threads",
                threads,
                "--out",
                out,
            ],
        );
        std::fs::read(dir.join(out)).unwrap()
    };
    assert_eq!(run("1", "a.exr"), run("2", "b.exr"));
}
