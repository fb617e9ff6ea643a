//! Random numbers for the path tracer. Each (pixel, sample index, seed) gets its own PCG32
//! stream, seeded from a hash of the three, so a pixel's value never depends on which
//! thread rendered it or how the image was split into tiles.

/// PCG32 (O'Neill 2014): 64-bit LCG state, 32-bit xorshift-rotate output.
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
    pub fn next_u32(&mut self) -> u32 {
        let old = self.state;
        self.state = old.wrapping_mul(6364136223846793005).wrapping_add(self.inc);
        let xorshifted = (((old >> 18) ^ old) >> 27) as u32;
        let rot = (old >> 59) as u32;
        xorshifted.rotate_right(rot)
    }

    /// Uniform in [0, 1): 24 random mantissa bits, so 1.0 is never returned.
    #[inline]
    pub fn next_f32(&mut self) -> f32 {
        (self.next_u32() >> 8) as f32 * (1.0 / 16_777_216.0)
    }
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
}
