//! LDR-FLIP (NVIDIA's perceptual image difference) of the Facade render against the
//! full-set render, beside relMSE: relMSE weighs every linear-radiance error alike, FLIP
//! weighs what a viewer would notice flipping between the two tone-mapped pictures. The
//! arithmetic is NVIDIA's reference C++ through the `nv-flip` crate, so the figures are
//! the published metric's, not a port's.

/// The reference tool's default observer: 0.7 m from a 0.7 m wide 3840-pixel display,
/// about 67.02 pixels per degree. Not nv-flip's rounded 67.0, so that our figures are the
/// ones `flip` prints for the same pictures.
const PIXELS_PER_DEGREE: f32 = 0.7 * (3840.0 / 0.7) * (std::f32::consts::PI / 180.0);

/// Per-pixel FLIP error in [0, 1] of `test` against `reference`, both 8-bit sRGB RGB,
/// row 0 at the top (what `images::tonemap` makes): FLIP is defined on the pictures a
/// viewer sees, so it takes the tone-mapped images, not the radiance.
pub(crate) fn flip_map(reference: &[u8], test: &[u8], width: u32, height: u32) -> Vec<f32> {
    let len = width as usize * height as usize * 3;
    assert!(
        reference.len() == len && test.len() == len,
        "flip_map: {width}x{height} RGB needs {len} bytes, got {} and {}",
        reference.len(),
        test.len()
    );
    if len == 0 {
        return Vec::new(); // the C++ filters are not meant for an empty image
    }
    let reference = nv_flip::FlipImageRgb8::with_data(width, height, reference);
    let test = nv_flip::FlipImageRgb8::with_data(width, height, test);
    nv_flip::flip(reference, test, PIXELS_PER_DEGREE).to_vec()
}

/// The mean of `map` over the pixels `mask` selects, the single figure FLIP's authors
/// recommend. None when no pixel is selected: a 0 would read as a perfect match.
pub(crate) fn mean_flip(map: &[f32], mask: impl Fn(usize) -> bool) -> Option<f64> {
    let (sum, n) = map
        .iter()
        .enumerate()
        .filter(|(i, _)| mask(*i))
        .fold((0.0, 0usize), |(sum, n), (_, &e)| (sum + e as f64, n + 1));
    (n > 0).then(|| sum / n as f64)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::{Path, PathBuf};
    use std::process::Command;

    fn data(name: &str) -> PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("tests/data/flip")
            .join(name)
    }

    /// An 8-bit RGB PNG as (width, height, pixels).
    fn read_rgb(path: &Path) -> (u32, u32, Vec<u8>) {
        let bytes = std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        let mut reader = png::Decoder::new(std::io::Cursor::new(bytes))
            .read_info()
            .unwrap();
        let mut buf = vec![0; reader.output_buffer_size().unwrap()];
        let info = reader.next_frame(&mut buf).unwrap();
        assert_eq!(
            (info.color_type, info.bit_depth),
            (png::ColorType::Rgb, png::BitDepth::Eight)
        );
        buf.truncate(info.buffer_size());
        (info.width, info.height, buf)
    }

    /// What NVIDIA's reference (`pip install flip-evaluator`, which tests/setup.sh
    /// installs) makes of `test` against `reference`: the mean it prints (6 decimals) and
    /// its error map as 8-bit grey (error x 255, rounded). Its command line, not its
    /// Python API: that one needs numpy to hand back the map.
    fn reference_flip(reference: &Path, test: &Path) -> (f64, Vec<u8>) {
        let scratch = tempfile::tempdir().unwrap();
        let out = Command::new("python3")
            .args([
                "-c",
                "from flip_evaluator.flip_python_api import main; main()",
            ])
            .args(["-v", "1", "-nm", "-b", "map", "-d"])
            .arg(scratch.path())
            .arg("-r")
            .arg(reference)
            .arg("-t")
            .arg(test)
            .output()
            .expect("python3 is needed to run flip-evaluator");
        let stdout = String::from_utf8_lossy(&out.stdout);
        assert!(
            out.status.success(),
            "flip-evaluator failed (missing? run tests/setup.sh, or \
             `python3 -m pip install flip-evaluator`):\n{stdout}{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let mean = stdout
            .lines()
            .find_map(|l| l.trim().strip_prefix("Mean:"))
            .unwrap_or_else(|| panic!("no mean in flip-evaluator's output:\n{stdout}"));
        let (_, _, grey) = read_rgb(&scratch.path().join("map.png"));
        (mean.trim().parse().unwrap(), grey)
    }

    #[test]
    fn flip_agrees_with_nvidias_reference() {
        let (w, h, reference) = read_rgb(&data("reference.png"));
        for name in ["blurred", "shifted", "noisier", "reference"] {
            let path = data(&format!("{name}.png"));
            let (theirs, grey) = reference_flip(&data("reference.png"), &path);
            let (tw, th, test) = read_rgb(&path);
            assert_eq!((tw, th), (w, h));
            let map = flip_map(&reference, &test, w, h);
            let ours = mean_flip(&map, |_| true).unwrap();
            let worst = map
                .iter()
                .zip(grey.chunks(3))
                .map(|(e, g)| (e * 255.0 - g[0] as f32).abs())
                .fold(0f32, f32::max);
            println!(
                "{name}: mean ours {ours:.7}, flip-evaluator {theirs:.6}; \
                 worst pixel {worst:.4}/255 off"
            );
            // Its mean has 6 decimals and its map 8 bits: beyond their rounding, only
            // f32 arithmetic order differs (both are NVIDIA's C++).
            assert!(
                (ours - theirs).abs() <= 1e-5,
                "{name}: mean FLIP {ours} vs flip-evaluator's {theirs}"
            );
            assert!(
                worst <= 0.501,
                "{name}: a pixel {worst}/255 off flip-evaluator's map (upside down?)"
            );
            if name == "reference" {
                assert_eq!(ours, 0.0, "identical images");
            } else {
                assert!(ours > 0.01, "{name}: {ours}");
            }
        }
    }

    #[test]
    fn mean_flip_is_over_the_selected_pixels_and_none_for_none() {
        let map = [0.1, 0.5, 0.3, 1.0];
        assert_eq!(mean_flip(&map, |i| i % 2 == 1), Some(0.75));
        assert_eq!(mean_flip(&map, |_| false), None);
        assert_eq!(mean_flip(&[], |_| true), None);
        assert!(flip_map(&[], &[], 0, 0).is_empty());
    }
}
