//! Exact duplicate triangles: the same three vertices (in f32, in the same winding) with
//! the same material and emission. A ray that hits one hits all of them at the same
//! distance, and the closest hit keeps one, so they add nothing to a picture; but many
//! of them share one bounding box, and the BVH builder (PLOC) merges boxes of equal cost
//! one pair per pass: 10,000 copies of one triangle took 4 s to build, 33,000 over a
//! minute (an OBJ face with repeated corners makes them). They are dropped before the
//! build, the first of each kept, so the result doesn't depend on how many there were.

use glam::Vec3A;

/// What makes two triangles the same: vertex bits in a canonical rotation (the winding
/// kept) and a caller-given `look` (material and emission).
fn key(v: [Vec3A; 3], look: u64) -> ([u32; 9], u64) {
    let bits = |p: Vec3A| [p.x.to_bits(), p.y.to_bits(), p.z.to_bits()];
    let b = v.map(bits);
    // Start at the smallest vertex: (a, b, c), (b, c, a) and (c, a, b) are one triangle.
    let first = (0..3).min_by_key(|&i| b[i]).unwrap_or(0);
    let mut k = [0u32; 9];
    for j in 0..3 {
        k[3 * j..3 * j + 3].copy_from_slice(&b[(first + j) % 3]);
    }
    (k, look)
}

fn hash(k: &([u32; 9], u64)) -> u64 {
    // FNV-1a: stable across runs and platforms (determinism of the kept set does not
    // depend on it; only speed does).
    let mut h = 0xcbf2_9ce4_8422_2325u64;
    for w in k.0.iter().map(|&w| w as u64).chain([k.1]) {
        for byte in w.to_le_bytes() {
            h = (h ^ byte as u64).wrapping_mul(0x0000_0100_0000_01b3);
        }
    }
    h
}

/// Which triangles to keep: `false` for every exact duplicate of an earlier one.
pub(crate) fn first_of_each(tris: &[[Vec3A; 3]], looks: &[u64]) -> Vec<bool> {
    let keys: Vec<([u32; 9], u64)> = tris.iter().zip(looks).map(|(t, &l)| key(*t, l)).collect();
    let mut order: Vec<(u64, u32)> = keys
        .iter()
        .enumerate()
        .map(|(i, k)| (hash(k), i as u32))
        .collect();
    // Equal hashes sort by index, so the first of a run is the earliest triangle.
    order.sort_unstable();
    let mut keep = vec![true; tris.len()];
    let mut run_start = 0;
    while run_start < order.len() {
        let mut run_end = run_start + 1;
        while run_end < order.len() && order[run_end].0 == order[run_start].0 {
            run_end += 1;
        }
        // A run of one hash: usually one key; compare keys to be exact (collisions).
        for i in run_start + 1..run_end {
            let ki = &keys[order[i].1 as usize];
            if (run_start..i).any(|j| keep[order[j].1 as usize] && &keys[order[j].1 as usize] == ki)
            {
                keep[order[i].1 as usize] = false;
            }
        }
        run_start = run_end;
    }
    keep
}

#[cfg(test)]
mod tests {
    use super::*;

    fn v(x: f32, y: f32, z: f32) -> Vec3A {
        Vec3A::new(x, y, z)
    }

    #[test]
    fn only_exact_duplicates_of_an_earlier_triangle_are_dropped() {
        let (a, b, c, d) = (v(0., 0., 0.), v(1., 0., 0.), v(0., 1., 0.), v(0., 0., 1.));
        let tris = [
            [a, b, c],
            [b, c, a], // the same triangle, rotated: dropped
            [a, c, b], // reversed winding (a back face): kept
            [a, b, c], // another material: kept
            [a, b, d],
            [c, a, b],                    // dropped
            [a, b, v(0., 1.0000001, 0.)], // one ulp off: kept
        ];
        let looks = [1, 1, 1, 2, 1, 1, 1];
        assert_eq!(
            first_of_each(&tris, &looks),
            [true, false, true, true, true, false, true]
        );
    }

    #[test]
    fn many_copies_leave_one_and_keep_no_others() {
        let t = [v(0., 0., 0.), v(1., 0., 0.), v(0., 1., 0.)];
        let mut tris = vec![t; 10_000];
        tris.push([v(5., 0., 0.), v(6., 0., 0.), v(5., 1., 0.)]);
        let keep = first_of_each(&tris, &vec![0; tris.len()]);
        assert_eq!(keep.iter().filter(|&&k| k).count(), 2);
        assert!(keep[0] && keep[10_000]);
    }
}
