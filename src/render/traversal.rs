//! Ray queries over an obvhs CWBVH: closest hit, and an early-exit occlusion test (the
//! semantics of obvhs' `ray_traverse` and `ray_traverse_miss`), run through obvhs' own
//! `traverse!` loop with two kernels of ours plugged in.
//!
//! Why not call obvhs' functions directly: profiling the Cornell box showed half the
//! render time in them, most of it converting each node's 8-bit child boxes to floats
//! four at a time, looping over the hit children bit by bit, and testing triangles one
//! at a time through a closure. Here, with AVX2, all eight children of a node are tested
//! at once and their hit bits gathered without a branch, and the triangles of a node's
//! hit leaves (consecutive BVH slots) are tested eight at a time from a
//! structure-of-arrays copy. Node layout, child order and the stack are obvhs'.
//!
//! The triangle test is Moller-Trumbore in obvhs' `RtTriangle` form (same edges and
//! normal, so the same barycentrics); the hit's barycentrics come out of it, so the caller
//! doesn't recompute them. Without AVX2 (a build for an older CPU) the same arithmetic
//! runs one lane at a time and nodes go through obvhs' own SSE test.

use glam::{UVec2, Vec3A};
use obvhs::cwbvh::CwBvh;
use obvhs::cwbvh::node::CwBvhNode;
use obvhs::ray::Ray;

/// Which children of `node` the ray segment [ray.tmin, tmax] enters, as obvhs' traversal
/// wants them: bits 24..32 for inner children (by traversal priority), the leaves'
/// triangles in bits 0..24.
#[inline(always)]
fn node_hits(node: &CwBvhNode, ray: &Ray, tmax: f32, oct_inv4: u32) -> u32 {
    #[cfg(all(
        target_arch = "x86_64",
        target_feature = "avx2",
        target_feature = "fma"
    ))]
    {
        // SAFETY: the cfg guarantees the instructions exist; loads read the node's own
        // 8-byte arrays.
        unsafe { node_hits_avx2(node, ray, tmax, oct_inv4) }
    }
    #[cfg(not(all(
        target_arch = "x86_64",
        target_feature = "avx2",
        target_feature = "fma"
    )))]
    {
        let clipped = Ray { tmax, ..*ray };
        node.intersect_ray(&clipped, oct_inv4)
    }
}

#[cfg(all(
    target_arch = "x86_64",
    target_feature = "avx2",
    target_feature = "fma"
))]
#[inline(always)]
unsafe fn node_hits_avx2(node: &CwBvhNode, ray: &Ray, tmax: f32, oct_inv4: u32) -> u32 {
    use std::arch::x86_64::*;
    // Children's boxes are 8-bit offsets on a grid of power-of-two spacing from node.p:
    // transform the ray into grid units once instead of decoding every box.
    let scale = node.compute_extent() * ray.inv_direction;
    let offset = (Vec3A::from(node.p) - ray.origin) * ray.inv_direction;
    unsafe {
        let load = |q: &[u8; 8]| {
            _mm256_cvtepi32_ps(_mm256_cvtepu8_epi32(_mm_loadl_epi64(
                q.as_ptr() as *const __m128i
            )))
        };
        // The near plane of each slab is the min plane unless the ray runs backwards.
        let slab = |lo: &[u8; 8], hi: &[u8; 8], negative: bool, s: f32, o: f32| {
            let (near, far) = if negative { (hi, lo) } else { (lo, hi) };
            let (s, o) = (_mm256_set1_ps(s), _mm256_set1_ps(o));
            (
                _mm256_fmadd_ps(load(near), s, o),
                _mm256_fmadd_ps(load(far), s, o),
            )
        };
        let d = ray.direction;
        let (nx, fx) = slab(
            &node.child_min_x,
            &node.child_max_x,
            d.x < 0.0,
            scale.x,
            offset.x,
        );
        let (ny, fy) = slab(
            &node.child_min_y,
            &node.child_max_y,
            d.y < 0.0,
            scale.y,
            offset.y,
        );
        let (nz, fz) = slab(
            &node.child_min_z,
            &node.child_max_z,
            d.z < 0.0,
            scale.z,
            offset.z,
        );
        let t_enter = _mm256_max_ps(
            _mm256_max_ps(nx, ny),
            _mm256_max_ps(nz, _mm256_set1_ps(ray.tmin)),
        );
        let t_leave = _mm256_min_ps(
            _mm256_min_ps(fx, fy),
            _mm256_min_ps(fz, _mm256_set1_ps(tmax)),
        );
        let entered = _mm256_castps_si256(_mm256_cmp_ps::<_CMP_LE_OQ>(t_enter, t_leave));

        // Each child contributes child_bits << bit_index (bytes of two u64s, see obvhs'
        // CwBvhNode::get_child_and_index_bits); empty slots have no bits.
        let (child_bits, bit_index) = node.get_child_and_index_bits(oct_inv4);
        let bits = _mm256_cvtepu8_epi32(_mm_cvtsi64_si128(child_bits as i64));
        let index = _mm256_cvtepu8_epi32(_mm_cvtsi64_si128(bit_index as i64));
        let mask = _mm256_and_si256(_mm256_sllv_epi32(bits, index), entered);
        let m = _mm_or_si128(
            _mm256_castsi256_si128(mask),
            _mm256_extracti128_si256::<1>(mask),
        );
        let m = _mm_or_si128(m, _mm_shuffle_epi32::<0b01_00_11_10>(m));
        let m = _mm_or_si128(m, _mm_shuffle_epi32::<0b10_11_00_01>(m));
        _mm_cvtsi128_si32(m) as u32
    }
}

/// Triangles by BVH slot, one array per coordinate, padded so that eight slots can be
/// loaded from any slot.
#[derive(Default)]
pub struct Triangles {
    /// v0, e1 = v0 - v1, e2 = v2 - v0, ng = e1 x e2; x, y, z of each.
    lanes: [Vec<f32>; 12],
    len: usize,
}

const LANES: usize = 8;

impl Triangles {
    /// `by_slot[i]` = the vertices of the triangle in BVH slot i.
    pub fn new(by_slot: impl ExactSizeIterator<Item = [Vec3A; 3]>) -> Triangles {
        let len = by_slot.len();
        let mut lanes: [Vec<f32>; 12] = std::array::from_fn(|_| Vec::with_capacity(len + LANES));
        for [a, b, c] in by_slot {
            let (e1, e2) = (a - b, c - a);
            let ng = e1.cross(e2);
            for (k, v) in [a, e1, e2, ng].into_iter().enumerate() {
                for axis in 0..3 {
                    lanes[k * 3 + axis].push(v[axis]);
                }
            }
        }
        for l in lanes.iter_mut() {
            l.resize(len + LANES, 0.0);
        }
        Triangles { lanes, len }
    }

    pub fn len(&self) -> usize {
        self.len
    }

    pub fn memory_bytes(&self) -> usize {
        self.lanes.iter().map(|l| l.len() * 4).sum()
    }
}

/// A ray's nearest hit among some triangles.
#[derive(Debug, Clone, Copy)]
pub struct TriangleHit {
    pub slot: u32,
    pub t: f32,
    /// Barycentric weights of the triangle's second and third vertex.
    pub b1: f32,
    pub b2: f32,
}

/// Tests the triangles in slots `base + i` for the set bits i of `mask` (i < 32);
/// returns the nearest hit in [ray.tmin, tmax], or None. `stop_at_any`: return the first
/// hit found (its t need not be the nearest).
#[inline(always)]
fn test_group(
    tris: &Triangles,
    ray: &Ray,
    tmax: f32,
    base: u32,
    mut mask: u32,
    stop_at_any: bool,
) -> Option<TriangleHit> {
    let mut best: Option<TriangleHit> = None;
    let mut limit = tmax;
    while mask != 0 {
        let first = mask.trailing_zeros();
        let window = (mask >> first) & 0xff;
        mask &= !(0xffu32 << first);
        if let Some(h) = test_window(tris, ray, limit, (base + first) as usize, window) {
            limit = h.t;
            best = Some(h);
            if stop_at_any {
                break;
            }
        }
    }
    best
}

/// The nearest hit in [ray.tmin, tmax] among slots `start + i`, i the set bits of the
/// 8-bit `lanes`.
#[cfg(all(
    target_arch = "x86_64",
    target_feature = "avx2",
    target_feature = "fma"
))]
#[inline(always)]
fn test_window(
    tris: &Triangles,
    ray: &Ray,
    tmax: f32,
    start: usize,
    lanes: u32,
) -> Option<TriangleHit> {
    use std::arch::x86_64::*;
    debug_assert!(start < tris.len());
    // SAFETY: every array holds len + LANES floats and start < len, so eight floats from
    // `start` are in bounds; the cfg guarantees AVX2 and FMA.
    unsafe {
        let ld = |k: usize| _mm256_loadu_ps(tris.lanes[k].as_ptr().add(start));
        let (ox, oy, oz) = (
            _mm256_set1_ps(ray.origin.x),
            _mm256_set1_ps(ray.origin.y),
            _mm256_set1_ps(ray.origin.z),
        );
        let (dx, dy, dz) = (
            _mm256_set1_ps(ray.direction.x),
            _mm256_set1_ps(ray.direction.y),
            _mm256_set1_ps(ray.direction.z),
        );
        let cx = _mm256_sub_ps(ld(0), ox);
        let cy = _mm256_sub_ps(ld(1), oy);
        let cz = _mm256_sub_ps(ld(2), oz);
        // r = d x c
        let rx = _mm256_fmsub_ps(dy, cz, _mm256_mul_ps(dz, cy));
        let ry = _mm256_fmsub_ps(dz, cx, _mm256_mul_ps(dx, cz));
        let rz = _mm256_fmsub_ps(dx, cy, _mm256_mul_ps(dy, cx));
        let dot = |ax, ay, az, k: usize| {
            _mm256_fmadd_ps(
                ax,
                ld(k),
                _mm256_fmadd_ps(ay, ld(k + 1), _mm256_mul_ps(az, ld(k + 2))),
            )
        };
        let den = dot(dx, dy, dz, 9);
        let inv_det = _mm256_div_ps(_mm256_set1_ps(1.0), den);
        let u = _mm256_mul_ps(dot(rx, ry, rz, 6), inv_det);
        let v = _mm256_mul_ps(dot(rx, ry, rz, 3), inv_det);
        let w = _mm256_sub_ps(_mm256_sub_ps(_mm256_set1_ps(1.0), u), v);
        let t = _mm256_mul_ps(dot(cx, cy, cz, 9), inv_det);
        let zero = _mm256_setzero_ps();
        let bit = _mm256_setr_epi32(1, 2, 4, 8, 16, 32, 64, 128);
        let selected = _mm256_castsi256_ps(_mm256_cmpeq_epi32(
            _mm256_and_si256(_mm256_set1_epi32(lanes as i32), bit),
            bit,
        ));
        let inside = _mm256_and_ps(
            _mm256_and_ps(
                _mm256_cmp_ps::<_CMP_GE_OQ>(u, zero),
                _mm256_cmp_ps::<_CMP_GE_OQ>(v, zero),
            ),
            _mm256_and_ps(
                _mm256_cmp_ps::<_CMP_GE_OQ>(w, zero),
                _mm256_cmp_ps::<_CMP_NEQ_OQ>(den, zero),
            ),
        );
        let in_range = _mm256_and_ps(
            _mm256_cmp_ps::<_CMP_GE_OQ>(t, _mm256_set1_ps(ray.tmin)),
            _mm256_cmp_ps::<_CMP_LE_OQ>(t, _mm256_set1_ps(tmax)),
        );
        let valid = _mm256_and_ps(_mm256_and_ps(selected, inside), in_range);
        let valid_bits = _mm256_movemask_ps(valid) as u32;
        if valid_bits == 0 {
            return None;
        }
        // The nearest valid lane (on equal t the lowest slot).
        let tv = _mm256_blendv_ps(_mm256_set1_ps(f32::INFINITY), t, valid);
        let m = _mm256_min_ps(tv, _mm256_permute2f128_ps::<1>(tv, tv));
        let m = _mm_min_ps(
            _mm256_castps256_ps128(m),
            _mm_permute_ps::<0b01_00_11_10>(_mm256_castps256_ps128(m)),
        );
        let m = _mm_min_ps(m, _mm_permute_ps::<0b10_11_00_01>(m));
        let t_min = _mm_cvtss_f32(m);
        let at_min = _mm256_movemask_ps(_mm256_cmp_ps::<_CMP_EQ_OQ>(tv, _mm256_set1_ps(t_min)))
            as u32
            & valid_bits;
        let lane = at_min.trailing_zeros() as usize;
        let mut ua = [0f32; 8];
        let mut va = [0f32; 8];
        _mm256_storeu_ps(ua.as_mut_ptr(), u);
        _mm256_storeu_ps(va.as_mut_ptr(), v);
        Some(TriangleHit {
            slot: (start + lane) as u32,
            t: t_min,
            b1: ua[lane],
            b2: va[lane],
        })
    }
}

/// One lane at a time, the same arithmetic as the AVX2 version.
#[cfg(not(all(
    target_arch = "x86_64",
    target_feature = "avx2",
    target_feature = "fma"
)))]
#[inline(always)]
fn test_window(
    tris: &Triangles,
    ray: &Ray,
    tmax: f32,
    start: usize,
    lanes: u32,
) -> Option<TriangleHit> {
    let mut best: Option<TriangleHit> = None;
    let mut bits = lanes;
    while bits != 0 {
        let i = start + bits.trailing_zeros() as usize;
        bits &= bits - 1;
        let l = |k: usize| tris.lanes[k][i];
        let v3 = |k: usize| Vec3A::new(l(k), l(k + 1), l(k + 2));
        let (v0, e1, e2, ng) = (v3(0), v3(3), v3(6), v3(9));
        let c = v0 - ray.origin;
        let r = ray.direction.cross(c);
        let den = ng.dot(ray.direction);
        let inv_det = 1.0 / den;
        let u = r.dot(e2) * inv_det;
        let v = r.dot(e1) * inv_det;
        let w = 1.0 - u - v;
        let t = ng.dot(c) * inv_det;
        let limit = best.map_or(tmax, |b| b.t);
        if den != 0.0 && u >= 0.0 && v >= 0.0 && w >= 0.0 && t >= ray.tmin && t <= limit {
            if best.is_none_or(|b| t < b.t) {
                best = Some(TriangleHit {
                    slot: i as u32,
                    t,
                    b1: u,
                    b2: v,
                });
            }
        }
    }
    best
}

/// The closest triangle the ray hits in [ray.tmin, ray.tmax], skipping the one in BVH slot
/// `skip`.
#[inline]
pub fn closest_hit(bvh: &CwBvh, tris: &Triangles, ray: &Ray, skip: u32) -> Option<TriangleHit> {
    if bvh.nodes.is_empty() {
        return None;
    }
    let mut tmax = ray.tmax;
    let mut best: Option<TriangleHit> = None;
    let mut state = bvh.new_traversal(ray.direction);
    let mut node;
    obvhs::traverse!(
        bvh,
        node,
        state,
        node_hits(node, ray, tmax, state.oct_inv4),
        {
            // The loop hands out a node's triangles one at a time; take the whole group
            // (the one handed out plus those still pending) and end its loop.
            let base = state.primitive_group.x;
            let mut group = state.primitive_group.y | 1 << (state.primitive_id - base);
            state.primitive_group.y = 0;
            if skip.wrapping_sub(base) < 32 {
                group &= !(1 << (skip - base));
            }
            if let Some(h) = test_group(tris, ray, tmax, base, group, false) {
                tmax = h.t;
                best = Some(h);
            }
        }
    );
    best
}

/// Whether any triangle but the one in slot `skip` blocks the ray within
/// [ray.tmin, ray.tmax]. Stops at the first blocker found.
#[inline]
pub fn occluded(bvh: &CwBvh, tris: &Triangles, ray: &Ray, skip: u32) -> bool {
    if bvh.nodes.is_empty() {
        return false;
    }
    let mut state = bvh.new_traversal(ray.direction);
    let mut node;
    let mut blocked = false;
    'search: {
        obvhs::traverse!(
            bvh,
            node,
            state,
            node_hits(node, ray, ray.tmax, state.oct_inv4),
            {
                let base = state.primitive_group.x;
                let mut group = state.primitive_group.y | 1 << (state.primitive_id - base);
                state.primitive_group.y = 0;
                if skip.wrapping_sub(base) < 32 {
                    group &= !(1 << (skip - base));
                }
                if test_group(tris, ray, ray.tmax, base, group, true).is_some() {
                    blocked = true;
                    break 'search;
                }
            }
        );
    }
    blocked
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::render::sampler::Rng;
    use obvhs::BvhBuildParams;
    use obvhs::rt_triangle::RtTriangle;
    use obvhs::triangle::Triangle;

    /// Against a brute-force loop over obvhs' own triangle test, on a random triangle soup
    /// large enough for several BVH levels and full leaves: the same nearest t (to
    /// rounding: ours uses FMA), the same triangle unless two are that close, and the
    /// same occlusion answer away from such ties.
    #[test]
    fn queries_agree_with_brute_force() {
        let mut rng = Rng::for_sample(9, 8, 7, 6);
        let mut r = || rng.next_f32() * 2.0 - 1.0;
        let soup: Vec<Triangle> = (0..3000)
            .map(|_| {
                let c = Vec3A::new(r(), r(), r()) * 10.0;
                let mut v = || c + Vec3A::new(r(), r(), r());
                Triangle {
                    v0: v(),
                    v1: v(),
                    v2: v(),
                }
            })
            .collect();
        let bvh = obvhs::cwbvh::builder::build_cwbvh_from_tris(
            &soup,
            BvhBuildParams::medium_build(),
            &mut std::time::Duration::default(),
        );
        let by_slot: Vec<Triangle> = bvh
            .primitive_indices
            .iter()
            .map(|&i| soup[i as usize])
            .collect();
        let tris = Triangles::new(by_slot.iter().map(|t| [t.v0, t.v1, t.v2]));
        let reference: Vec<RtTriangle> = by_slot.iter().map(RtTriangle::from).collect();
        let (mut hits, mut blocked_checked) = (0, 0);
        for i in 0..4000 {
            let o = Vec3A::new(r(), r(), r()) * 12.0;
            let d = Vec3A::new(r(), r(), r()).normalize();
            let tmax = if i % 2 == 0 { f32::INFINITY } else { 8.0 };
            let skip = if i % 3 == 0 {
                (i as u32 * 7) % 3000
            } else {
                u32::MAX
            };
            let ray = Ray::new(o, d, 0.0, tmax);
            let brute = reference
                .iter()
                .enumerate()
                .filter(|(s, _)| *s as u32 != skip)
                .map(|(s, t)| (s as u32, t.intersect(&ray)))
                .filter(|(_, t)| t.is_finite() && *t <= tmax)
                .min_by(|a, b| a.1.total_cmp(&b.1));
            let ours = closest_hit(&bvh, &tris, &ray, skip);
            match (ours, brute) {
                (None, None) => {}
                (Some(h), Some((slot, t))) => {
                    hits += 1;
                    assert!(
                        (h.t - t).abs() <= 1e-4 * t.max(1.0),
                        "ray {i}: t {} vs {t}",
                        h.t
                    );
                    if h.slot != slot {
                        let other = reference[h.slot as usize].intersect(&ray);
                        assert!((other - t).abs() <= 1e-4 * t.max(1.0), "ray {i}: slot");
                    }
                    let p = o + d * h.t;
                    let [a, b, c] = [0, 1, 2].map(|k| match k {
                        0 => by_slot[h.slot as usize].v0,
                        1 => by_slot[h.slot as usize].v1,
                        _ => by_slot[h.slot as usize].v2,
                    });
                    let q = a * (1.0 - h.b1 - h.b2) + b * h.b1 + c * h.b2;
                    assert!((p - q).length() < 1e-3, "ray {i}: barycentrics");
                }
                (a, b) => {
                    // Only a grazing hit at the edge of a triangle may differ.
                    let t = a.map(|h| h.t).or(b.map(|b| b.1)).unwrap();
                    let s = a.map(|h| h.slot).or(b.map(|b| b.0)).unwrap();
                    let tri = &by_slot[s as usize];
                    let rt = RtTriangle::from(tri);
                    let uv = rt.compute_barycentric(&ray);
                    let edge = uv.x.min(uv.y).min(1.0 - uv.x - uv.y).abs();
                    assert!(
                        edge < 1e-4,
                        "ray {i}: one found a hit at t {t}, the other none"
                    );
                }
            }
            // Occlusion: compare away from the ends of the segment.
            let brute_blocked = brute.is_some_and(|(_, t)| t < tmax);
            if brute.is_none_or(|(_, t)| (t - tmax).abs() > 1e-3) {
                blocked_checked += 1;
                assert_eq!(occluded(&bvh, &tris, &ray, skip), brute_blocked, "ray {i}");
            }
        }
        assert!(
            hits > 1000,
            "only {hits} rays hit: the test isn't testing much"
        );
        assert!(blocked_checked > 3000);
    }
}
