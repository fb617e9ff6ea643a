//! Piecewise-constant distributions for importance sampling (lights by power, environment
//! texels by luminance).

/// A discrete distribution over `n` bins with a continuous extension on [0, 1), sampled
/// with Walker's alias method (Vose's construction): `u * n` picks a bin's column, and the
/// column's fraction decides between the bin and its alias. That is one memory access
/// per sample where a binary search over the cumulative sums took log2(n) dependent ones:
/// on the living room's 2048x1024 sky map (16 MiB of sums) that search cost a tenth of
/// the instructions and more of the time, waiting for cache misses, and the demo street's
/// 1.3M emissive triangles were searched the same way.
///
/// The probabilities are exactly the normalised weights, as with the sums; only which
/// u falls into which bin differs (so the noise, not the expectation, changes).
/// [`Distribution2D`]'s rows keep their probabilities apart from the columns
/// ([`SplitColumn`]), for callers that store each cell's density with the cell.
#[derive(Debug, Clone)]
pub(crate) struct Distribution1D {
    /// One column per bin, so a sample reads one 16-byte entry.
    columns: Vec<Column>,
    total: f64,
}

/// Column `i` of the alias table: bin `i` with probability `keep` (of the column's
/// 1 / n), else bin `alias`; and both bins' probabilities.
#[derive(Debug, Clone, Copy)]
struct Column {
    keep: f32,
    alias: u32,
    pmf: f32,
    alias_pmf: f32,
}

/// Column `i` of an alias table whose probabilities are kept apart (a
/// [`Distribution2D`]'s rows): bin `i` with probability `keep` (of the column's 1 / n),
/// else bin `alias`. Half a [`Column`], so that a sky map's table is 16 MiB, not 32.
#[derive(Debug, Clone, Copy)]
struct SplitColumn {
    keep: f32,
    alias: u32,
}

/// An alias table (Vose): each bin's probability, and each column's `keep` and `alias`.
struct AliasTable {
    total: f64,
    pmf: Vec<f64>,
    keep: Vec<f64>,
    alias: Vec<u32>,
}

/// The alias table of `weights`. Weights must be finite and non-negative; if they sum to
/// zero, the table is uniform.
fn alias_table(weights: &[f64]) -> AliasTable {
    let n = weights.len();
    assert!(n > 0, "a distribution needs at least one bin");
    assert!(u32::try_from(n).is_ok(), "alias indices are u32");
    let total: f64 = weights.iter().sum();
    debug_assert!(weights.iter().all(|w| w.is_finite() && *w >= 0.0));
    let pmf: Vec<f64> = if total > 0.0 {
        weights.iter().map(|w| w / total).collect()
    } else {
        vec![1.0 / n as f64; n]
    };
    // Vose: each column holds what it can of its own bin (scaled so a column holds 1)
    // and is topped up from one bin that has more than 1.
    let mut scaled: Vec<f64> = pmf.iter().map(|p| p * n as f64).collect();
    let mut keep = vec![1f64; n];
    let mut alias: Vec<u32> = (0..n as u32).collect();
    let (mut small, mut large): (Vec<u32>, Vec<u32>) =
        (0..n as u32).partition(|&i| scaled[i as usize] < 1.0);
    // Empty bins are served first (the stack's top), so none is left over should
    // rounding empty `large` early: a left-over column keeps its own bin.
    small.sort_by_key(|&i| scaled[i as usize] == 0.0);
    while let (Some(&s), Some(&l)) = (small.last(), large.last()) {
        small.pop();
        keep[s as usize] = scaled[s as usize];
        alias[s as usize] = l;
        scaled[l as usize] -= 1.0 - scaled[s as usize];
        if scaled[l as usize] < 1.0 {
            large.pop();
            small.push(l);
        }
    }
    // What is left holds 1 up to rounding: its columns keep their own bin.
    AliasTable {
        total,
        pmf,
        keep,
        alias,
    }
}

/// The alias table of `weights` ([`alias_table`]), appended to `columns`; returns the
/// weights' sum.
fn push_alias_table(weights: &[f64], columns: &mut Vec<Column>) -> f64 {
    let t = alias_table(weights);
    columns.extend((0..weights.len()).map(|i| Column {
        keep: t.keep[i] as f32,
        alias: t.alias[i],
        pmf: t.pmf[i] as f32,
        alias_pmf: t.pmf[t.alias[i] as usize] as f32,
    }));
    t.total
}

/// The column `u` reads in a table of `n`, and the fraction of it `u` falls at.
///
/// Why `u` is an f64 (53 random bits, [`super::sampler::Rng::next_f64`]): the fraction
/// decides between a column's bin and its alias, and it has the bits of `u` that the
/// column did not take. An f32's 24 left 13 for a sky map's 2048 columns and 2 for the
/// demo street's 1.3M lamp triangles (after the light's choice took one or two), so a bin
/// was drawn with a probability off its pmf by up to 10% and 76x respectively for the dim
/// ones (every 24-bit u enumerated, weights 0.05 to 100): next-event estimation divided by
/// a pmf that was not the one sampled.
#[inline(always)]
fn column_of(n: usize, u: f64) -> (usize, f32) {
    let x = u * n as f64;
    // Clamped first (NaN to n - 1: both comparisons fail), so that the conversion needs
    // none of a saturating cast's fix-ups; as comparisons, not `min`/`max`, for the same
    // reason.
    let last = (n - 1) as f64;
    let below = if x < last { x } else { last };
    let clamped = if below > 0.0 { below } else { 0.0 };
    // SAFETY: `clamped` is finite and in [0, n - 1], and alias tables index with u32.
    let i = unsafe { clamped.to_int_unchecked::<u32>() } as usize;
    (i, (x - i as f64) as f32)
}

/// A bin of the table `columns` chosen with `u`, its probability, and `u` remapped to
/// [0, 1) inside the bin.
#[inline(always)]
fn sample_discrete_in(columns: &[Column], u: f64) -> (usize, f32, f32) {
    let (i, f) = column_of(columns.len(), u);
    let c = &columns[i];
    let (bin, pmf, remapped) = if f < c.keep {
        (i, c.pmf, f / c.keep)
    } else {
        (c.alias as usize, c.alias_pmf, (f - c.keep) / (1.0 - c.keep))
    };
    (bin, pmf, remapped.min(1.0 - f32::EPSILON))
}

/// A bin of the table `columns` chosen with `u`, and `u` remapped to [0, 1) inside it:
/// [`sample_discrete_in`] without the probability, the same bin and bits.
///
/// The branch between a column's bin and its alias is as random as `u` where a column is
/// split, yet as selects (`select_unpredictable`, tried 2026-12-25) it saved 0.46M of the
/// living room's 41M simulated mispredictions (cachegrind `--branch-sim=yes`, 2 spp) for
/// 46M more instructions. The time `perf` puts on the branch is the wait for the column.
#[inline(always)]
fn sample_split_in(columns: &[SplitColumn], u: f64) -> (usize, f32) {
    let (i, f) = column_of(columns.len(), u);
    let c = &columns[i];
    let (bin, remapped) = if f < c.keep {
        (i, f / c.keep)
    } else {
        (c.alias as usize, (f - c.keep) / (1.0 - c.keep))
    };
    (bin, remapped.min(1.0 - f32::EPSILON))
}

/// A point in [0, 1) with density proportional to the table's weights, its density, its
/// bin, and where in the bin it lies.
#[inline(always)]
fn sample_continuous_in(columns: &[Column], u: f64) -> (f32, f32, usize, f32) {
    let (i, pmf, du) = sample_discrete_in(columns, u);
    let n = columns.len() as f32;
    let x = ((i as f32 + du) / n).min(1.0 - f32::EPSILON);
    (x, pmf * n, i, du)
}

/// Density anywhere in bin `i` of the table (the continuous extension).
#[inline(always)]
fn pdf_continuous_in(columns: &[Column], i: usize) -> f32 {
    columns[i].pmf * columns.len() as f32
}

impl Distribution1D {
    /// Weights must be finite and non-negative. If they sum to zero, the distribution is
    /// uniform (callers that need "no light at all" check `total()` themselves). They are
    /// f64 so that powers of extreme emitters (radiance near f32::MAX times area) neither
    /// overflow nor lose the small ones beside them.
    pub(crate) fn new(weights: Vec<f64>) -> Self {
        // On huge pages when large: power sampling among a million emissive triangles
        // reads a column at random.
        let mut columns = super::memory::vec_on_huge_pages(weights.len());
        let total = push_alias_table(&weights, &mut columns);
        Distribution1D { columns, total }
    }

    pub(crate) fn total(&self) -> f64 {
        self.total
    }

    /// Probability of choosing bin `i`.
    #[inline]
    pub(crate) fn pmf(&self, i: usize) -> f32 {
        self.columns[i].pmf
    }

    /// A bin chosen in proportion to its weight, its probability, and `u` remapped to
    /// [0, 1) inside the bin (so it can be reused).
    #[inline]
    pub(crate) fn sample_discrete(&self, u: f64) -> (usize, f32, f32) {
        sample_discrete_in(&self.columns, u)
    }

    /// A point in [0, 1) with density proportional to the weights, its density, its bin,
    /// and where in the bin it lies (in [0, 1)).
    #[inline]
    pub(crate) fn sample_continuous(&self, u: f64) -> (f32, f32, usize, f32) {
        sample_continuous_in(&self.columns, u)
    }

    pub(crate) fn memory_bytes(&self) -> usize {
        self.columns.len() * size_of::<Column>()
    }
}

/// A discrete distribution whose probabilities its caller keeps with its own data (power
/// sampling's, in each emissive triangle's record): [`Distribution1D`]'s sampling, the
/// same bins and bits, from 8-byte columns ([`SplitColumn`]; the demo street's 1.3M lamp
/// triangles: 10 MiB instead of 21).
#[derive(Debug, Clone)]
pub(crate) struct SplitDistribution1D {
    columns: Vec<SplitColumn>,
}

impl SplitDistribution1D {
    /// As [`Distribution1D::new`]; also returns each bin's probability (as
    /// [`Distribution1D::pmf`] gives it).
    pub(crate) fn new(weights: &[f64]) -> (Self, Vec<f32>) {
        let t = alias_table(weights);
        let mut columns = super::memory::vec_on_huge_pages(weights.len());
        columns.extend(t.keep.iter().zip(&t.alias).map(|(k, a)| SplitColumn {
            keep: *k as f32,
            alias: *a,
        }));
        (
            SplitDistribution1D { columns },
            t.pmf.iter().map(|p| *p as f32).collect(),
        )
    }

    /// A bin chosen in proportion to its weight, and `u` remapped to [0, 1) inside it.
    #[inline]
    pub(crate) fn sample(&self, u: f64) -> (usize, f32) {
        sample_split_in(&self.columns, u)
    }

    /// Starts loading the column `sample(u)` will read; returns its index (the bin chosen
    /// unless the column's alias is).
    #[inline]
    pub(crate) fn prefetch_sample(&self, u: f64) -> usize {
        let (i, _) = column_of(self.columns.len(), u);
        super::memory::prefetch(&self.columns[i]);
        i
    }

    pub(crate) fn memory_bytes(&self) -> usize {
        self.columns.len() * size_of::<SplitColumn>()
    }
}

/// A piecewise-constant density on [0,1)^2 over a `width` x `height` grid: a marginal
/// over rows, then a conditional per row.
#[derive(Debug, Clone)]
pub(crate) struct Distribution2D {
    width: usize,
    /// Row `y`'s alias table is `conditional[y * width..][..width]`: one allocation, on
    /// huge pages (a sky map's, read at random, was 16 MiB when it was sampled by texel).
    conditional: Vec<SplitColumn>,
    /// Cell (x, y)'s probability within its row, at `y * width + x`. Apart from the
    /// columns, so that a sample reads 8 bytes where it read 16: a caller that keeps
    /// each cell's density with its own data ([`Distribution2D::sample_cell_in_row`],
    /// the sky map's texels) never reads this at all.
    conditional_pmf: Vec<f32>,
    marginal: Distribution1D,
}

/// A row of a [`Distribution2D`] as its marginal drew it: v in [0, 1), its density, the
/// row, and where in the row v lies (in [0, 1)).
#[derive(Debug, Clone, Copy)]
pub(crate) struct RowDraw {
    v: f32,
    pdf_v: f32,
    row: usize,
    dv: f32,
}

/// A point a [`Distribution2D`] drew: (u, v) in [0, 1)^2, its cell [x, y], and where in the
/// cell it lies (each in [0, 1)).
#[derive(Debug, Clone, Copy)]
pub(crate) struct CellDraw {
    pub uv: [f32; 2],
    pub cell: [usize; 2],
    pub within: [f32; 2],
}

impl Distribution2D {
    pub(crate) fn new(weights: &[f64], width: usize, height: usize) -> Self {
        assert_eq!(weights.len(), width * height);
        let mut conditional = super::memory::vec_on_huge_pages(weights.len());
        let mut conditional_pmf = super::memory::vec_on_huge_pages(weights.len());
        let row_totals = weights
            .chunks_exact(width)
            .map(|r| {
                let t = alias_table(r);
                conditional.extend(t.keep.iter().zip(&t.alias).map(|(k, a)| SplitColumn {
                    keep: *k as f32,
                    alias: *a,
                }));
                conditional_pmf.extend(t.pmf.iter().map(|p| *p as f32));
                t.total
            })
            .collect();
        Distribution2D {
            width,
            conditional,
            conditional_pmf,
            marginal: Distribution1D::new(row_totals),
        }
    }

    #[inline(always)]
    fn row(&self, y: usize) -> &[SplitColumn] {
        &self.conditional[y * self.width..][..self.width]
    }

    /// The density anywhere in cell `x` of row `y` given the row (the continuous
    /// extension of its table).
    #[inline(always)]
    fn pdf_in_row(&self, x: usize, y: usize) -> f32 {
        self.conditional_pmf[y * self.width + x] * self.width as f32
    }

    pub(crate) fn total(&self) -> f64 {
        self.marginal.total()
    }

    /// (u, v) in [0,1)^2 and the density there.
    pub(crate) fn sample(&self, u0: f64, u1: f64) -> ([f32; 2], f32) {
        self.sample_in_row(self.draw_row(u1), u0)
    }

    /// The first half of `sample(_, u1)`: the row its marginal picks. Drawn apart so
    /// that the row's column can be loaded ([`Distribution2D::prefetch_in_row`]) while
    /// other work goes on, and the marginal not sampled twice.
    #[inline]
    pub(crate) fn draw_row(&self, u1: f64) -> RowDraw {
        let (v, pdf_v, row, dv) = self.marginal.sample_continuous(u1);
        RowDraw { v, pdf_v, row, dv }
    }

    /// Starts loading the column `sample_in_row(row, u0)` will read (the marginal is
    /// small and in cache; a sky map's rows, read at random, can be megabytes: 16 MiB
    /// for the living room's 2048x1024 sampled by texel, 256 KiB in its 8x8 blocks).
    #[inline]
    pub(crate) fn prefetch_in_row(&self, row: RowDraw, u0: f64) {
        super::memory::prefetch(
            &self.conditional[row.row * self.width + column_of(self.width, u0).0],
        );
    }

    /// Bytes of its tables.
    pub(crate) fn memory_bytes(&self) -> usize {
        self.conditional.len() * size_of::<SplitColumn>()
            + self.conditional_pmf.len() * size_of::<f32>()
            + self.marginal.memory_bytes()
    }

    /// The second half of `sample(u0, _)`, in the row drawn.
    pub(crate) fn sample_in_row(&self, row: RowDraw, u0: f64) -> ([f32; 2], f32) {
        let CellDraw {
            uv, cell: [x, y], ..
        } = self.sample_cell_in_row(row, u0);
        (uv, self.pdf_in_row(x, y) * row.pdf_v)
    }

    /// `sample_in_row` without the density: the point and its cell, whose
    /// [`Distribution2D::cell_density`] is the density `sample_in_row` gives (the same
    /// bits) for a caller that stores it with the cell's own data.
    #[inline]
    pub(crate) fn sample_cell_in_row(&self, row: RowDraw, u0: f64) -> CellDraw {
        let (x, du) = sample_split_in(self.row(row.row), u0);
        let n = self.width as f32;
        let u = ((x as f32 + du) / n).min(1.0 - f32::EPSILON);
        CellDraw {
            uv: [u, row.v],
            cell: [x, row.row],
            within: [du, row.dv],
        }
    }

    /// The density `pdf` gives anywhere in cell (`x`, `y`), as `pdf` and
    /// `sample_in_row` compute it (the same bits).
    pub(crate) fn cell_density(&self, x: usize, y: usize) -> f32 {
        pdf_continuous_in(&self.marginal.columns, y) * self.pdf_in_row(x, y)
    }

    /// The cell (x, y) that (u, v) in [0,1)^2 falls in.
    #[inline]
    pub(crate) fn cell(&self, u: f32, v: f32) -> (usize, usize) {
        let at = |t: f32, n: usize| ((t * n as f32) as usize).min(n - 1);
        (at(u, self.width), at(v, self.marginal.columns.len()))
    }

    pub(crate) fn pdf(&self, u: f32, v: f32) -> f32 {
        let (x, y) = self.cell(u, v);
        self.cell_density(x, y)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::render::sampler::Rng;

    /// The fraction that chooses between a column's bin and its alias keeps its
    /// precision in a table of millions: with an f32 u (24 bits) a table of 1.3M left it
    /// about 4 values (every 24-bit u enumerated: bins drawn up to 76x their pmf).
    #[test]
    fn the_alias_fraction_is_exact_in_large_tables() {
        let mut rng = Rng::for_sample(5, 6, 7, 8);
        for n in [2048usize, 1_300_000, 1 << 24] {
            for _ in 0..10_000 {
                let i = (rng.next_f64() * n as f64) as usize;
                let f0 = rng.next_f32();
                let (column, f) = column_of(n, (i as f64 + f0 as f64) / n as f64);
                assert_eq!(column, i, "n {n}");
                assert!((f - f0).abs() <= 1e-6, "n {n}, column {i}: {f} for {f0}");
            }
        }
        // And the stream's f64 has its 53 bits: below 1, and low bits that vary.
        let us: Vec<f64> = (0..1000).map(|_| rng.next_f64()).collect();
        assert!(us.iter().all(|u| (0.0..1.0).contains(u)));
        let low = |u: f64| ((u * (1u64 << 53) as f64) as u64) & 0x7ff;
        assert!(us.iter().filter(|&&u| low(u) != 0).count() > 990);
    }

    /// The split tables draw the bins and remapped u of the whole ones, bit for bit, and
    /// give the same probabilities: the images do not depend on which a caller uses.
    #[test]
    fn split_tables_sample_as_whole_ones() {
        let w: Vec<f64> = (0..3000)
            .map(|i| ((i * 7919) % 101) as f64 * 0.37)
            .collect();
        let whole = Distribution1D::new(w.clone());
        let (split, pmf) = SplitDistribution1D::new(&w);
        assert!((0..w.len()).all(|i| pmf[i] == whole.pmf(i)));
        let (width, height) = (300, 10);
        let d2 = Distribution2D::new(&w, width, height);
        let mut rng = Rng::for_sample(1, 1, 2, 3);
        for _ in 0..100_000 {
            let u = rng.next_f64();
            let (bin, _, r) = whole.sample_discrete(u);
            let (split_bin, split_r) = split.sample(u);
            assert_eq!((bin, r.to_bits()), (split_bin, split_r.to_bits()));
            let row = d2.draw_row(rng.next_f64());
            let u0 = rng.next_f64();
            let (p, pdf) = d2.sample_in_row(row, u0);
            let CellDraw {
                uv: q,
                cell: [x, y],
                within,
            } = d2.sample_cell_in_row(row, u0);
            assert_eq!(p, q);
            assert!(x < width && y < height);
            // Where in the cell it lies is where the point is, to rounding.
            for (t, (c, n, f)) in q
                .iter()
                .zip([(x, width, within[0]), (y, height, within[1])])
            {
                assert!((0.0..1.0).contains(&f));
                assert!(
                    (t * n as f32 - (c as f32 + f)).abs() < 1e-3,
                    "{t} in cell {c} at {f}"
                );
            }
            assert_eq!(pdf.to_bits(), d2.cell_density(x, y).to_bits());
        }
    }

    #[test]
    fn discrete_sampling_follows_weights_and_skips_empty_bins() {
        let d = Distribution1D::new(vec![1.0, 0.0, 3.0]);
        let mut counts = [0usize; 3];
        let n = 40_000;
        for k in 0..n {
            let u = (k as f64 + 0.5) / n as f64;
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

    /// The alias table reproduces the weights (skewed, with empty bins and one that holds
    /// most of the mass), and the remapped u is uniform inside the chosen bin.
    #[test]
    fn alias_table_matches_weights() {
        let mut w: Vec<f64> = (0..1000).map(|i| ((i * 7919) % 13) as f64).collect();
        w[500] = 5000.0;
        let d = Distribution1D::new(w.clone());
        let total: f64 = w.iter().sum();
        let n = 1 << 22;
        let mut counts = vec![0usize; w.len()];
        let mut remapped_sum = vec![0f64; w.len()];
        for k in 0..n {
            let u = (k as f64 + 0.5) / n as f64;
            let (i, pmf, r) = d.sample_discrete(u);
            assert!(w[i] > 0.0, "empty bin {i} chosen");
            assert_eq!(pmf, (w[i] / total) as f32);
            assert!((0.0..1.0).contains(&r));
            counts[i] += 1;
            remapped_sum[i] += r as f64;
        }
        for i in 0..w.len() {
            let p = w[i] / total;
            let got = counts[i] as f64 / n as f64;
            // Each column rounds its split to the grid of u: an error of one grid step per
            // column the bin takes part in.
            assert!(
                (got - p).abs() <= 4.0 / n as f64 + 2e-5 * p,
                "bin {i}: {got} vs {p}"
            );
            if counts[i] > 100 {
                assert!(
                    (remapped_sum[i] / counts[i] as f64 - 0.5).abs() < 0.02,
                    "bin {i}"
                );
            }
        }
    }
}
