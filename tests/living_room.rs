//! The living room (examples/living-room/scene.yaml: textures, vertex normals, masked
//! leaves, a sky map) against Mitsuba 3.9.1's render of the same reduction
//! (tests/tools/living_room_mitsuba.py, stored in tests/data/living-room/).

use crate::common::*;
use facade::render::RenderSettings;
use facade::settings::Spp;

const REFERENCE: &str = "tests/data/living-room/mitsuba3_living_room_160x90_2048spp.exr";
/// What facade renders per seed: enough that its noise, after 8 x 8 block averaging,
/// shows a wrong texture, normal or mask, and little enough for a test (~20 s on 2 cores
/// for both seeds).
const SPP: u32 = 64;

#[test]
fn living_room_matches_mitsuba_with_textures_normals_and_masks() {
    let mut scene =
        facade::scene::load_file(&repo().join("examples/living-room/scene.yaml")).unwrap();
    let img = facade::exr_io::read(&repo().join(REFERENCE)).unwrap();
    let (w, h) = (img.width, img.height);
    let reference = img.rgb().unwrap();
    scene.cameras[0].width = w as u32;
    scene.cameras[0].height = h as u32;
    let settings = |seed| RenderSettings {
        spp: Spp::new(SPP).unwrap(),
        seed,
        ..Default::default()
    };
    let (a, stats) = render_scene(&scene, &settings(1));
    let (b, _) = render_scene(&scene, &settings(2));
    let (a, b) = (rgb_of(&a), rgb_of(&b));

    let (m_ref, m_a, m_b) = (mean_rgb(&reference), mean_rgb(&a), mean_rgb(&b));
    let blocks = |x: &[[f32; 3]]| block_average(x, w, h, 8);
    let r = blocks(&reference);
    let err_ref = rel_mse(&blocks(&a), &r);
    let err_seeds = rel_mse(&blocks(&a), &blocks(&b));
    eprintln!(
        "living room {w}x{h}, {SPP} spp: mean ours {m_a:?} (seed 2 {m_b:?}) vs Mitsuba {m_ref:?}; \
         relMSE(8x8) vs Mitsuba {err_ref:.3e}, seed-to-seed {err_seeds:.3e}; {:.1} s a render",
        stats.wall_seconds
    );
    for c in 0..3 {
        let rel = (m_a[c] - m_ref[c]).abs() / m_ref[c];
        assert!(
            rel < 0.01,
            "mean channel {c}: ours {} vs Mitsuba {} ({:.2}% off)",
            m_a[c],
            m_ref[c],
            rel * 100.0
        );
    }
    // One render is half the seed-to-seed distance from the truth on average; the
    // reference's own noise (2048 spp) is 1/32 of ours. A distance to Mitsuba of at
    // most the seed-to-seed one leaves room for chance, not for a systematic error.
    assert!(
        err_ref <= err_seeds,
        "relMSE vs Mitsuba {err_ref:.3e} exceeds our own seed-to-seed noise {err_seeds:.3e}"
    );
}
