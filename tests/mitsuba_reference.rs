//! The Cornell box against Mitsuba 3's own render (../shared/reference/cornell-box/).

use crate::common::*;
use facade::render::RenderSettings;
use facade::settings::Spp;

const REFERENCE: &str = "reference/cornell-box/mitsuba3_cornell_256_4096spp.exr";

fn reference() -> (Vec<[f32; 3]>, usize, usize) {
    let img = facade::exr_io::read(&shared().join(REFERENCE)).unwrap();
    (img.rgb().unwrap(), img.width, img.height)
}

#[test]
fn cornell_box_matches_mitsuba() {
    let scene = facade::scene::load_file(&repo().join("examples/cornell-box/scene.yaml")).unwrap();
    let (ref_rgb, w, h) = reference();
    assert_eq!((w, h), (256, 256));
    let spp = 256;
    let settings = |seed| RenderSettings {
        spp: Spp::new(spp).unwrap(),
        seed,
        ..Default::default()
    };
    let (a, _) = render_scene(&scene, &settings(1));
    let (b, _) = render_scene(&scene, &settings(2));
    let (a, b) = (rgb_of(&a), rgb_of(&b));

    let m_ref = mean_rgb(&ref_rgb);
    let m_a = mean_rgb(&a);
    // The reference README states the mean; make sure we read the file right.
    for (c, expected) in [0.244431, 0.141450, 0.060013].iter().enumerate() {
        assert!(
            (m_ref[c] - expected).abs() < 1e-5,
            "reference mean channel {c}: {}",
            m_ref[c]
        );
    }
    // Measured: within 0.05% per channel (README); the mean's own noise at 256 spp over
    // 65536 pixels is ~0.015%. 0.2% leaves room for that, not for a wrong light or wall.
    for c in 0..3 {
        let rel = (m_a[c] - m_ref[c]).abs() / m_ref[c];
        assert!(
            rel < 0.002,
            "mean channel {c}: ours {} vs Mitsuba {} ({:.3}% off)",
            m_a[c],
            m_ref[c],
            rel * 100.0
        );
    }

    let blocks = |x: &[[f32; 3]]| block_average(x, 256, 256, 8);
    let r = blocks(&ref_rgb);
    let err_ref = rel_mse(&blocks(&a), &r);
    // Our own seed-to-seed noise at this spp: two independent renders, compared the same
    // way. The distance to Mitsuba may exceed it only by the reference's own noise and
    // sampling: a systematic difference (a wrong wall, light or depth rule) is far larger.
    let err_seeds = rel_mse(&blocks(&a), &blocks(&b));
    eprintln!(
        "Cornell box, {spp} spp: mean ours {m_a:?} vs Mitsuba {m_ref:?}; relMSE(8x8) vs Mitsuba {err_ref:.3e}, seed-to-seed {err_seeds:.3e}"
    );
    // Measured on this renderer at 256 spp: seed-to-seed ~3e-5 (so one render is ~1.5e-5
    // from the truth), vs Mitsuba ~2e-5. A threshold of 1e-4 is ~5x the noise-only
    // expectation; a 1% brightness error alone would add 1e-4.
    assert!(
        err_ref < 1e-4,
        "relMSE vs Mitsuba {err_ref:.3e} (seed-to-seed {err_seeds:.3e})"
    );
    assert!(
        err_ref < 4.0 * err_seeds.max(2.5e-5),
        "relMSE vs Mitsuba {err_ref:.3e} is out of proportion to our noise {err_seeds:.3e}"
    );
}
