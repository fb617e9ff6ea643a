//! Pictures for the report: tone-mapped PNG thumbnails and false-colour error heatmaps,
//! made in memory (the tasks write them).

/// The pictures of a validated frame, in the order the report shows them.
pub(crate) const PICTURES: [&str; 3] = ["reference", "facade", "heatmap"];

/// The file a shot_metrics task writes one of a frame's [`PICTURES`] to.
pub(crate) fn frame_picture(frame: i64, what: &str) -> String {
    format!("frame_{frame}_{what}.png")
}

/// The name the report gives a shot's frame picture (in `img/` beside index.html).
pub(crate) fn report_picture(shot: &str, frame: i64, what: &str) -> String {
    format!("{}_{frame}_{what}.png", crate::sequence::slug(shot))
}

/// An 8-bit RGB image as PNG bytes.
pub(crate) fn encode_png(
    width: u32,
    height: u32,
    rgb: &[u8],
) -> Result<Vec<u8>, png::EncodingError> {
    let mut bytes = Vec::new();
    {
        let mut enc = png::Encoder::new(&mut bytes, width, height);
        enc.set_color(png::ColorType::Rgb);
        enc.set_depth(png::BitDepth::Eight);
        let mut w = enc.write_header()?;
        w.write_image_data(rgb)?;
    }
    Ok(bytes)
}

fn srgb(v: f32) -> u8 {
    let v = v.clamp(0.0, 1.0);
    let s = if v <= 0.0031308 {
        12.92 * v
    } else {
        1.055 * v.powf(1.0 / 2.4) - 0.055
    };
    (s * 255.0 + 0.5) as u8
}

fn luminance(p: &[f32; 4]) -> f32 {
    0.2126 * p[0] + 0.7152 * p[1] + 0.0722 * p[2]
}

/// An exposure that maps the 95th-percentile luminance of `image` to 0.8: applied to both
/// the reference and the Facade render so they compare.
pub(crate) fn exposure(image: &[[f32; 4]]) -> f32 {
    let mut l: Vec<f32> = image
        .iter()
        .map(luminance)
        .filter(|v| v.is_finite() && *v > 0.0)
        .collect();
    if l.is_empty() {
        return 1.0;
    }
    let k = ((l.len() as f64 * 0.95) as usize).min(l.len() - 1);
    let (_, v, _) = l.select_nth_unstable_by(k, |a, b| a.partial_cmp(b).unwrap());
    0.8 / v.max(1e-12)
}

/// sRGB 8-bit; unless `background`, uncovered pixels (alpha 0) blend to neutral grey.
pub(crate) fn tonemap(image: &[[f32; 4]], exposure: f32, background: bool) -> Vec<u8> {
    let mut out = Vec::with_capacity(image.len() * 3);
    for p in image {
        let a = if background { 1.0 } else { p[3] };
        for &channel in &p[..3] {
            let v = channel * exposure;
            let v = v / (1.0 + v * 0.15); // a gentle shoulder so lamps don't clip flat
            out.push(srgb(v * a + 0.18 * (1.0 - a)));
        }
    }
    out
}

/// The colour of t in [0, 1] on a perceptually ordered ramp (dark blue -> yellow).
pub(crate) fn ramp(t: f32) -> [u8; 3] {
    const STOPS: [[f32; 3]; 5] = [
        [0.05, 0.03, 0.25],
        [0.25, 0.15, 0.55],
        [0.6, 0.2, 0.45],
        [0.95, 0.45, 0.15],
        [1.0, 0.95, 0.3],
    ];
    let t = t.clamp(0.0, 1.0) * (STOPS.len() - 1) as f32;
    let i = (t as usize).min(STOPS.len() - 2);
    let f = t - i as f32;
    let c = |k: usize| STOPS[i][k] * (1.0 - f) + STOPS[i + 1][k] * f;
    [
        (c(0) * 255.0) as u8,
        (c(1) * 255.0) as u8,
        (c(2) * 255.0) as u8,
    ]
}

/// Per-pixel relative squared error (x - y)^2 / (y^2 + 0.01), channel mean, on a log scale
/// from 10^lo to 10^hi; pixels outside `mask` grey.
pub(crate) fn heatmap(
    x: &[[f32; 4]],
    y: &[[f32; 4]],
    mask: impl Fn(usize) -> bool,
    lo: f32,
    hi: f32,
) -> Vec<u8> {
    let mut out = Vec::with_capacity(x.len() * 3);
    for i in 0..x.len() {
        if !mask(i) {
            out.extend_from_slice(&[90, 90, 90]);
            continue;
        }
        let mut e = 0.0;
        for c in 0..3 {
            let d = x[i][c] - y[i][c];
            e += d * d / (y[i][c] * y[i][c] + 0.01);
        }
        let t = ((e / 3.0).max(1e-30).log10() - lo) / (hi - lo);
        out.extend_from_slice(&ramp(t));
    }
    out
}
