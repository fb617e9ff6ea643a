//! Random numbers for the path tracer. Each (pixel, sample index, seed) gets its own PCG32
//! stream, seeded from a hash of the three, so a pixel's value never depends on which
//! thread rendered it or how the image was split into tiles.

/// PCG32 (O'Neill 2014): 64-bit LCG state, 32-bit xorshift-rotate output.
///
/// Tried on 2026-12-25 and not kept: SplitMix64 (a 64-bit draw each, so a 53-bit uniform
/// in one draw instead of two): the Cornell box's render traced 0.4% more instructions
/// for as many rays (6.15 a sample against 6.16 on its other streams; callgrind, 16 spp).
/// Its mix costs more than PCG32's output, and most draws are f32s.
#[derive(Clone)]
pub struct Rng {
    state: u64,
    inc: u64,
}

/// splitmix64's finaliser: a bijective mix with good avalanche.
#[inline]
fn mix64(mut z: u64) -> u64 {
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58476d1ce4e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d049bb133111eb);
    z ^ (z >> 31)
}

/// A uniform number in [0, 1) that is a fixed function of (`a`, `b`): a random decision
/// that needs no state, so it is the same whichever order it is asked in (a masked
/// triangle met by one ray, decided inside the BVH traversal).
#[inline]
pub(crate) fn unit_hash(a: u64, b: u64) -> f32 {
    (mix64(mix64(a) ^ b) >> 40) as f32 * (1.0 / 16_777_216.0)
}

impl Rng {
    /// The stream of sample `sample` of pixel (x, y) in full-image coordinates.
    pub fn for_sample(x: u32, y: u32, sample: u32, seed: u64) -> Rng {
        let pixel = ((y as u64) << 32) | x as u64;
        let h1 = mix64(mix64(pixel ^ mix64(seed)) ^ sample as u64);
        let h2 = mix64(h1 ^ 0x9e3779b97f4a7c15);
        let mut rng = Rng {
            state: 0,
            inc: (h2 << 1) | 1,
        };
        rng.next_u32();
        rng.state = rng.state.wrapping_add(h1);
        rng.next_u32();
        rng
    }

    #[inline]
    pub(crate) fn next_u32(&mut self) -> u32 {
        let old = self.state;
        self.state = old.wrapping_mul(6364136223846793005).wrapping_add(self.inc);
        let xorshifted = (((old >> 18) ^ old) >> 27) as u32;
        let rot = (old >> 59) as u32;
        xorshifted.rotate_right(rot)
    }

    /// Uniform in [0, 1) with 53 random bits (two numbers of the stream), for discrete
    /// choices among many bins, where an f32's 24 bits run out
    /// (`distribution::column_of` says by how much).
    #[inline]
    pub(crate) fn next_f64(&mut self) -> f64 {
        let hi = (self.next_u32() as u64) << 21;
        let lo = (self.next_u32() >> 11) as u64;
        (hi | lo) as f64 * (1.0 / 9_007_199_254_740_992.0)
    }

    /// Uniform in [0, 1): 24 random mantissa bits, so 1.0 is never returned.
    #[inline]
    pub fn next_f32(&mut self) -> f32 {
        (self.next_u32() >> 8) as f32 * (1.0 / 16_777_216.0)
    }
}

/// `u` in [0, 1) as an f32, still below 1 (rounding to nearest could reach it).
#[inline]
pub(crate) fn unit_f32(u: f64) -> f32 {
    (u as f32).min(1.0 - f32::EPSILON / 2.0)
}

/// (sin, cos) of the angle 2 pi u, for u in [0, 1): the azimuth of a sampled direction.
/// Reduced to an eighth of a turn and evaluated by Taylor polynomials whose truncation
/// error (< 1e-10) is below f32 rounding, so the result is as accurate as libm's and
/// sin^2 + cos^2 = 1 to rounding (callers rely on that to skip normalising), with no
/// call: libm's sincosf was 3.5% of the Cornell box's render time.
///
/// Tried on 2026-12-25 and not kept: Horner's steps as fused multiply-adds (`mul_add`,
/// one term of sin fewer; worst error 8.2e-8 against 9.7e-8). The Cornell box's render
/// traced 0.15% fewer instructions (callgrind, 16 spp); too little to change every image's
/// bits for.
#[inline]
pub(crate) fn sin_cos_turns(u: f32) -> (f32, f32) {
    let quarter = (u * 4.0).round();
    let r = (u - quarter * 0.25) * std::f32::consts::TAU;
    let r2 = r * r;
    let s = r
        * (1.0
            + r2 * (-1.0 / 6.0
                + r2 * (1.0 / 120.0
                    + r2 * (-1.0 / 5040.0 + r2 * (1.0 / 362_880.0 + r2 * (-1.0 / 39_916_800.0))))));
    let c = 1.0
        + r2 * (-0.5
            + r2 * (1.0 / 24.0
                + r2 * (-1.0 / 720.0 + r2 * (1.0 / 40_320.0 + r2 * (-1.0 / 3_628_800.0)))));
    // Rotate by the quarter turn without branching on it (it is random, and a match
    // compiled to a jump table mispredicted three times in four): quarters 1 and 3 swap
    // sin and cos, sin is negative in quarters 2 and 3, cos in 1 and 2.
    // quarter mod 4 from the float's bits: adding 1.5 * 2^23 puts an integer of
    // magnitude below 2^22 in the low mantissa bits, two's complement. `as i32` took
    // five instructions more to saturate, on every sampled direction.
    let q = (quarter + 12_582_912.0).to_bits() & 3;
    let swap = 0u32.wrapping_sub(q & 1);
    let (sb, cb) = (s.to_bits(), c.to_bits());
    let sin = (sb & !swap) | (cb & swap);
    let cos = (cb & !swap) | (sb & swap);
    (
        f32::from_bits(sin ^ ((q & 2) << 30)),
        f32::from_bits(cos ^ (((q + 1) & 2) << 30)),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn streams_are_reproducible_and_distinct() {
        let a: Vec<u32> = {
            let mut r = Rng::for_sample(3, 4, 5, 6);
            (0..8).map(|_| r.next_u32()).collect()
        };
        let b: Vec<u32> = {
            let mut r = Rng::for_sample(3, 4, 5, 6);
            (0..8).map(|_| r.next_u32()).collect()
        };
        let c: Vec<u32> = {
            let mut r = Rng::for_sample(4, 3, 5, 6);
            (0..8).map(|_| r.next_u32()).collect()
        };
        let d: Vec<u32> = {
            let mut r = Rng::for_sample(3, 4, 5, 7);
            (0..8).map(|_| r.next_u32()).collect()
        };
        assert_eq!(a, b);
        assert_ne!(a, c);
        assert_ne!(a, d);
    }

    #[test]
    fn uniform_mean_and_range() {
        let mut r = Rng::for_sample(0, 0, 0, 0);
        let n = 200_000;
        let mut sum = 0.0f64;
        for _ in 0..n {
            let u = r.next_f32();
            assert!((0.0..1.0).contains(&u));
            sum += u as f64;
        }
        assert!((sum / n as f64 - 0.5).abs() < 0.005);
    }

    #[test]
    fn sin_cos_turns_matches_libm() {
        let (mut worst, mut worst_norm) = (0f64, 0f64);
        for k in 0..=1_000_000u32 {
            let u = (k as f32 / 1_000_000.0).min(1.0 - f32::EPSILON);
            let (s, c) = sin_cos_turns(u);
            let a = u as f64 * std::f64::consts::TAU;
            worst = worst
                .max((s as f64 - a.sin()).abs())
                .max((c as f64 - a.cos()).abs());
            worst_norm = worst_norm.max(((s as f64).hypot(c as f64) - 1.0).abs());
        }
        // A few f32 roundings (an ulp at 1 is 1.2e-7).
        assert!(worst < 2.5e-7, "worst error {worst}");
        assert!(worst_norm < 2.5e-7, "worst |(sin, cos)| - 1: {worst_norm}");
    }
}
