//! Statistics of Monte Carlo images: how noisy a render is, and how far one render's
//! expectation is from another's, with a confidence interval. Pure arithmetic over
//! pixels; the renders that feed it and the report that shows it live elsewhere.
//!
//! Every render the measurement makes is two independent halves `a`, `b` (disjoint sample
//! streams) whose mean is the image. Per pixel and channel:
//! - `(a - b)^2 / 4` is an unbiased estimate of the variance of the mean image;
//! - for a test render `F` and a reference `R`, `(Fa - Ra) * (Fb - Rb)` is an unbiased
//!   estimate of the squared bias `(E[F] - E[R])^2`: the two factors are independent, so
//!   the expectation of their product is the product of their expectations. No noise
//!   term has to be subtracted, so the estimate is not a small difference of large
//!   numbers when the renders are noisy.
//!
//! Both are made relative as relMSE is: divided by `R^2 + RELMSE_EPSILON`. For the bias,
//! that `R` must come from samples the numerator does not use: dividing by the mean of
//! `Ra` and `Rb` weights pixels where the reference came out dark more, exactly where
//! `(Fa - Ra)(Fb - Rb)` came out large, and read a Cornell box 10% too bright as 14% more
//! biased than it is (10% too dark: 7% less). The reference renders a third stream for
//! the denominator; what is left is second order (E[1/X] > 1/E[X]) and always makes the
//! bias read a little high, the conservative side.

/// The relMSE denominator's offset: keeps near-black pixels from dominating.
pub(crate) const RELMSE_EPSILON: f64 = 0.01;

/// Side of the square pixel blocks the bootstrap resamples. Larger than the footprint of
/// anything that correlates neighbouring pixels' errors (the pixel filter, a Facade
/// texel seen across a few pixels), small enough that a 160x90 frame has 200+ blocks.
pub(crate) const BLOCK: u32 = 8;

/// Resamples of the bootstrap: the 2.5% and 97.5% quantiles of 2000 resamples move by
/// well under a tenth of the interval's width between seeds.
pub(crate) const RESAMPLES: usize = 2000;

/// Pixels of one image, RGBA, row-major.
pub type Pixels<'a> = &'a [[f32; 4]];

/// One render's two independent halves.
#[derive(Clone, Copy)]
pub struct Halves<'a> {
    pub a: Pixels<'a>,
    pub b: Pixels<'a>,
}

impl Halves<'_> {
    /// The image the halves make: their mean, pixel by pixel.
    pub fn image(&self) -> Vec<[f32; 4]> {
        self.a
            .iter()
            .zip(self.b)
            .map(|(a, b)| [0, 1, 2, 3].map(|c| 0.5 * a[c] + 0.5 * b[c]))
            .collect()
    }

    fn mean(&self, i: usize, c: usize) -> f64 {
        0.5 * (self.a[i][c] as f64 + self.b[i][c] as f64)
    }

    /// Unbiased estimate of the variance of the mean of the halves.
    fn variance(&self, i: usize, c: usize) -> f64 {
        (self.a[i][c] as f64 - self.b[i][c] as f64).powi(2) / 4.0
    }
}

fn relative(v: f64, reference: f64) -> f64 {
    v / (reference * reference + RELMSE_EPSILON)
}

/// Noise (relMSE of the image against its own expectation) of a render from its halves,
/// relative to `reference` (the render itself when it is the reference), over `mask`.
pub fn noise_relmse(render: Halves, reference: Halves, mask: &[bool]) -> f64 {
    let (mut s, mut n) = (0.0, 0usize);
    for (i, _) in mask.iter().enumerate().filter(|(_, m)| **m) {
        n += 1;
        for c in 0..3 {
            s += relative(render.variance(i, c), reference.mean(i, c));
        }
    }
    s / (3 * n.max(1)) as f64
}

/// Per-block sums of a per-pixel quantity over the masked pixels of one frame: what the
/// bootstrap resamples.
#[derive(Debug, Clone, Default)]
pub struct Blocks {
    pub sums: Vec<f64>,
    pub counts: Vec<u32>,
}

impl Blocks {
    /// `value(i)` summed over the masked pixels of each `BLOCK` x `BLOCK` block; blocks
    /// without a masked pixel are left out.
    pub(crate) fn of(
        width: u32,
        height: u32,
        mask: &[bool],
        value: impl Fn(usize) -> f64,
    ) -> Blocks {
        let (bw, bh) = (width.div_ceil(BLOCK), height.div_ceil(BLOCK));
        let mut sums = vec![0.0; (bw * bh) as usize];
        let mut counts = vec![0u32; (bw * bh) as usize];
        for y in 0..height {
            for x in 0..width {
                let i = (y * width + x) as usize;
                if mask[i] {
                    let b = ((y / BLOCK) * bw + x / BLOCK) as usize;
                    sums[b] += value(i);
                    counts[b] += 1;
                }
            }
        }
        let keep: Vec<usize> = (0..sums.len()).filter(|&b| counts[b] > 0).collect();
        Blocks {
            sums: keep.iter().map(|&b| sums[b]).collect(),
            counts: keep.iter().map(|&b| counts[b]).collect(),
        }
    }

    /// The mean over every pixel counted, or None if there is none.
    pub fn mean(&self) -> Option<f64> {
        let n: u64 = self.counts.iter().map(|&c| c as u64).sum();
        (n > 0).then(|| self.sums.iter().sum::<f64>() / n as f64)
    }
}

/// The squared-bias estimate of a test render against a reference, per pixel (mean of
/// the three channels), relative as relMSE is: see the module's comment.
pub fn bias_blocks(
    test: Halves,
    reference: Halves,
    denominator: Pixels,
    width: u32,
    height: u32,
    mask: &[bool],
) -> Blocks {
    Blocks::of(width, height, mask, |i| {
        (0..3)
            .map(|c| {
                let da = test.a[i][c] as f64 - reference.a[i][c] as f64;
                let db = test.b[i][c] as f64 - reference.b[i][c] as f64;
                relative(da * db, denominator[i][c] as f64)
            })
            .sum::<f64>()
            / 3.0
    })
}

/// A two-sided 95% interval.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Interval {
    pub lo: f64,
    pub hi: f64,
}

/// An estimate of a mean over frames with its 95% interval.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Estimate {
    pub value: f64,
    pub ci95: Interval,
}

/// splitmix64: a fixed, seedable stream, so an interval (or a generated set) is the same
/// on every run and machine.
pub(crate) struct SplitMix(pub(crate) u64);

impl SplitMix {
    pub(crate) fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }

    /// Uniform in [0, 1).
    pub(crate) fn unit(&mut self) -> f64 {
        (self.next() >> 11) as f64 / (1u64 << 53) as f64
    }

    fn below(&mut self, n: usize) -> usize {
        (self.unit() * n as f64) as usize
    }
}

/// The mean over frames of each frame's per-pixel mean, with a 95% percentile interval
/// from a block bootstrap: each resample draws every frame's blocks with replacement
/// (frames stay separate strata). Resampling pixels treats the frame's pixels as a sample
/// of its content, so spatial variation of the error widens the interval as noise does:
/// conservative, never narrower than the noise alone warrants. None without any pixel.
pub fn bootstrap_mean(frames: &[Blocks], seed: u64) -> Option<Estimate> {
    let frames: Vec<&Blocks> = frames.iter().filter(|f| !f.sums.is_empty()).collect();
    if frames.is_empty() {
        return None;
    }
    let nf = frames.len() as f64;
    let value = frames.iter().filter_map(|f| f.mean()).sum::<f64>() / nf;
    let mut rng = SplitMix(seed);
    let mut means: Vec<f64> = (0..RESAMPLES)
        .map(|_| {
            frames
                .iter()
                .map(|f| {
                    let (mut s, mut n) = (0.0, 0u64);
                    for _ in 0..f.sums.len() {
                        let b = rng.below(f.sums.len());
                        s += f.sums[b];
                        n += f.counts[b] as u64;
                    }
                    s / n as f64
                })
                .sum::<f64>()
                / nf
        })
        .collect();
    means.sort_by(f64::total_cmp);
    let q = |p: f64| means[((p * (RESAMPLES - 1) as f64).round() as usize).min(RESAMPLES - 1)];
    Some(Estimate {
        value,
        ci95: Interval {
            lo: q(0.025),
            hi: q(0.975),
        },
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A standard normal draw (Box-Muller) from the test's own stream.
    fn normal(rng: &mut SplitMix) -> f64 {
        let u1 = ((rng.next() >> 11) as f64 + 0.5) / (1u64 << 53) as f64;
        let u2 = (rng.next() >> 11) as f64 / (1u64 << 53) as f64;
        (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    }

    /// A render of `truth` as two halves with per-pixel noise of standard deviation
    /// `sigma * truth` (Monte Carlo noise grows with radiance) in each half.
    fn render(
        truth: &[[f32; 4]],
        sigma: f64,
        rng: &mut SplitMix,
    ) -> (Vec<[f32; 4]>, Vec<[f32; 4]>) {
        let mut half = || {
            truth
                .iter()
                .map(|p| {
                    let mut q = *p;
                    for v in q.iter_mut().take(3) {
                        *v = (*v as f64 * (1.0 + sigma * normal(rng))) as f32;
                    }
                    q
                })
                .collect::<Vec<_>>()
        };
        (half(), half())
    }

    #[test]
    fn noise_of_halves_is_their_variance_relative_to_the_reference() {
        let r = [[1.0f32, 1.0, 1.0, 1.0]; 2];
        let a = [[1.2f32, 1.2, 1.2, 1.0], [1.0; 4]];
        let b = [[0.8f32, 0.8, 0.8, 1.0], [1.0; 4]];
        let reference = Halves { a: &r, b: &r };
        let n = noise_relmse(Halves { a: &a, b: &b }, reference, &[true, false]);
        let expected = (0.4f32 as f64).powi(2) / 4.0 / 1.01;
        assert!((n - expected).abs() < 1e-6, "{n} vs {expected}");
        assert_eq!(noise_relmse(reference, reference, &[true, true]), 0.0);
    }

    #[test]
    fn blocks_cover_every_masked_pixel_once() {
        let (w, h) = (20u32, 11u32);
        let mask: Vec<bool> = (0..w * h).map(|i| i % 3 != 0).collect();
        let b = Blocks::of(w, h, &mask, |i| i as f64);
        let n: u32 = b.counts.iter().sum();
        assert_eq!(n as usize, mask.iter().filter(|m| **m).count());
        let expected: f64 = (0..(w * h) as usize)
            .filter(|&i| mask[i])
            .map(|i| i as f64)
            .sum();
        assert_eq!(b.sums.iter().sum::<f64>(), expected);
        assert_eq!(b.sums.len(), 6, "3 x 2 blocks of 8, all with pixels");
    }

    /// The method's own check: a test render whose expectation is the reference's scaled
    /// by a known factor k has a known bias, (k-1)^2 T^2 / (T^2 + eps) averaged; over 200
    /// seeds, the 95% interval covers it at least 90% of the time and the estimate is
    /// centred on it; a render with no bias gets an interval around 0.
    #[test]
    fn the_interval_covers_a_known_bias() {
        let (w, h) = (64u32, 48u32);
        let mask = vec![true; (w * h) as usize];
        // A frame with structure: a gradient and a brighter disc.
        let truth: Vec<[f32; 4]> = (0..w * h)
            .map(|i| {
                let (x, y) = ((i % w) as f32 / w as f32, (i / w) as f32 / h as f32);
                let disc = if (x - 0.5).powi(2) + (y - 0.5).powi(2) < 0.05 {
                    2.0
                } else {
                    0.0
                };
                let v = 0.05 + 0.5 * x + disc;
                [v, 0.8 * v, 0.6 * v, 1.0]
            })
            .collect();
        let k = 1.04f32;
        let scaled: Vec<[f32; 4]> = truth
            .iter()
            .map(|p| [p[0] * k, p[1] * k, p[2] * k, 1.0])
            .collect();
        let true_bias = truth
            .iter()
            .flat_map(|p| p[..3].iter())
            .map(|&t| {
                let t = t as f64;
                ((k as f64 - 1.0) * t).powi(2) / (t * t + RELMSE_EPSILON)
            })
            .sum::<f64>()
            / (3 * truth.len()) as f64;
        let (mut covered, mut covered_zero, mut sum) = (0, 0, 0.0);
        let seeds = 200;
        for seed in 0..seeds {
            let mut rng = SplitMix(1000 + seed);
            // A converged reference (2% noise per half) and a noisy test render (30%).
            let (ra, rb) = render(&truth, 0.02, &mut rng);
            let (rc, _) = render(&truth, 0.02, &mut rng);
            let (fa, fb) = render(&scaled, 0.3, &mut rng);
            let (ua, ub) = render(&truth, 0.3, &mut rng);
            let reference = Halves { a: &ra, b: &rb };
            let blocks = bias_blocks(Halves { a: &fa, b: &fb }, reference, &rc, w, h, &mask);
            let e = bootstrap_mean(&[blocks], seed).unwrap();
            covered += (e.ci95.lo <= true_bias && true_bias <= e.ci95.hi) as u32;
            sum += e.value;
            let unbiased = bias_blocks(Halves { a: &ua, b: &ub }, reference, &rc, w, h, &mask);
            let z = bootstrap_mean(&[unbiased], seed).unwrap();
            covered_zero += (z.ci95.lo <= 0.0 && 0.0 <= z.ci95.hi) as u32;
        }
        assert!(
            covered >= 180,
            "covered {covered}/{seeds} (truth {true_bias:.3e})"
        );
        assert!(covered_zero >= 180, "zero covered {covered_zero}/{seeds}");
        let mean = sum / seeds as f64;
        assert!(
            (mean - true_bias).abs() < 0.1 * true_bias,
            "mean estimate {mean:.3e} vs truth {true_bias:.3e}"
        );
    }
}
