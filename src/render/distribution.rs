//! Piecewise-constant distributions for importance sampling (lights by power, environment
//! texels by luminance).

/// A discrete distribution over `n` bins with a continuous extension on [0, 1).
#[derive(Debug, Clone)]
pub(crate) struct Distribution1D {
    /// Number of bins.
    n: usize,
    /// Normalised cumulative sums, `cdf[0] = 0`, `cdf[n] = 1`.
    cdf: Vec<f64>,
    total: f64,
}

impl Distribution1D {
    /// Weights must be finite and non-negative. If they sum to zero, the distribution is
    /// uniform (callers that need "no light at all" check `total()` themselves). They are
    /// f64 so that powers of extreme emitters (radiance near f32::MAX times area) neither
    /// overflow nor lose the small ones beside them.
    pub(crate) fn new(weights: Vec<f64>) -> Self {
        let n = weights.len();
        assert!(n > 0, "a distribution needs at least one bin");
        let mut cdf = Vec::with_capacity(n + 1);
        cdf.push(0.0f64);
        let mut acc = 0.0f64;
        for w in &weights {
            debug_assert!(w.is_finite() && *w >= 0.0);
            acc += *w;
            cdf.push(acc);
        }
        let total = acc;
        if total > 0.0 {
            for c in cdf.iter_mut() {
                *c /= total;
            }
        } else {
            for (i, c) in cdf.iter_mut().enumerate() {
                *c = i as f64 / n as f64;
            }
        }
        *cdf.last_mut().unwrap() = 1.0;
        Distribution1D { n, cdf, total }
    }

    pub(crate) fn total(&self) -> f64 {
        self.total
    }

    /// The bin that contains `u` in [0, 1).
    #[inline]
    fn find(&self, u: f64) -> usize {
        // Largest i with cdf[i] <= u, skipping empty bins.
        let i = self.cdf.partition_point(|&c| c <= u);
        i.saturating_sub(1).min(self.n - 1)
    }

    /// Probability of choosing bin `i`.
    #[inline]
    pub(crate) fn pmf(&self, i: usize) -> f32 {
        (self.cdf[i + 1] - self.cdf[i]) as f32
    }

    /// A bin chosen in proportion to its weight, its probability, and `u` remapped to
    /// [0, 1) inside the bin (so it can be reused).
    #[inline]
    pub(crate) fn sample_discrete(&self, u: f32) -> (usize, f32, f32) {
        let u = u as f64;
        let i = self.find(u);
        let (lo, hi) = (self.cdf[i], self.cdf[i + 1]);
        let remapped = if hi > lo {
            ((u - lo) / (hi - lo)).min(1.0 - f64::EPSILON)
        } else {
            0.0
        };
        (i, (hi - lo) as f32, remapped as f32)
    }

    /// A point in [0, 1) with density proportional to the weights, its density, and bin.
    #[inline]
    pub(crate) fn sample_continuous(&self, u: f32) -> (f32, f32, usize) {
        let (i, pmf, du) = self.sample_discrete(u);
        let n = self.n as f32;
        let x = ((i as f32 + du) / n).min(1.0 - f32::EPSILON);
        (x, pmf * n, i)
    }

    /// Density at a point of [0, 1) (the continuous extension).
    #[inline]
    pub(crate) fn pdf_continuous(&self, x: f32) -> f32 {
        let n = self.n;
        let i = ((x * n as f32) as usize).min(n - 1);
        self.pmf(i) * n as f32
    }
}

/// A piecewise-constant density on [0,1)^2 over a `width` x `height` grid: a marginal
/// over rows, then a conditional per row.
#[derive(Debug, Clone)]
pub(crate) struct Distribution2D {
    rows: Vec<Distribution1D>,
    marginal: Distribution1D,
}

impl Distribution2D {
    pub(crate) fn new(weights: &[f64], width: usize, height: usize) -> Self {
        assert_eq!(weights.len(), width * height);
        let rows: Vec<Distribution1D> = weights
            .chunks_exact(width)
            .map(|r| Distribution1D::new(r.to_vec()))
            .collect();
        let marginal = Distribution1D::new(rows.iter().map(|r| r.total()).collect());
        Distribution2D { rows, marginal }
    }

    pub(crate) fn total(&self) -> f64 {
        self.marginal.total()
    }

    /// (u, v) in [0,1)^2 and the density there.
    pub(crate) fn sample(&self, u0: f32, u1: f32) -> ([f32; 2], f32) {
        let (v, pdf_v, row) = self.marginal.sample_continuous(u1);
        let (u, pdf_u, _) = self.rows[row].sample_continuous(u0);
        ([u, v], pdf_u * pdf_v)
    }

    pub(crate) fn pdf(&self, u: f32, v: f32) -> f32 {
        let h = self.rows.len();
        let row = ((v * h as f32) as usize).min(h - 1);
        self.marginal.pdf_continuous(v) * self.rows[row].pdf_continuous(u)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn discrete_sampling_follows_weights_and_skips_empty_bins() {
        let d = Distribution1D::new(vec![1.0, 0.0, 3.0]);
        let mut counts = [0usize; 3];
        let n = 40_000;
        for k in 0..n {
            let u = (k as f32 + 0.5) / n as f32;
            counts[d.sample_discrete(u).0] += 1;
        }
        assert_eq!(counts[1], 0);
        assert!((counts[0] as f64 / n as f64 - 0.25).abs() < 0.001);
        assert!((d.pmf(2) - 0.75).abs() < 1e-6);
    }

    #[test]
    fn pdf_2d_integrates_to_one_and_matches_sampling() {
        let w: Vec<f64> = (0..12).map(|i| (i % 5) as f64 + 0.5).collect();
        let d = Distribution2D::new(&w, 4, 3);
        let n = 200;
        let mut integral = 0.0;
        for i in 0..n {
            for j in 0..n {
                integral += d.pdf((i as f32 + 0.5) / n as f32, (j as f32 + 0.5) / n as f32) as f64;
            }
        }
        assert!((integral / (n * n) as f64 - 1.0).abs() < 1e-4);
        let ([u, v], pdf) = d.sample(0.3, 0.7);
        assert!((d.pdf(u, v) - pdf).abs() < 1e-5 * pdf);
    }
}
