//! A light BVH for next-event estimation with many emitters (issue 14), in the manner of
//! Conty & Kulla 2018 and pbrt-v4's `BVHLightSampler`: a binary tree over the emissive
//! triangles whose nodes bound their lights' positions (a box), emission directions (a
//! cone: axis and cos theta_o, with cos theta_e for the spread about it; every emitter
//! here is a one-sided triangle, theta_e = pi/2) and power. From a shading point (p, n)
//! sampling descends choosing a child with probability proportional to a conservative
//! bound of what it could send to p (`Node::importance`); the light's probability is
//! the product of the choices. A leaf holds one triangle, or the two of a quad (they
//! touch and face the same way), chosen between by power.
//!
//! Its density must be the one the integrator's MIS weight is told, exactly: `pmf`
//! replays the descent along the light's bit trail (a bit per level: 0 first child, 1
//! second), with the same arithmetic in the same order, so it returns the bits `sample`
//! returned. Where both children's importance is zero or not finite (a point inside both
//! boxes at a degenerate place, overflow) the choice falls back to the children's power,
//! in both, so no light the tree holds has probability zero unless a sibling's bound
//! says it can't reach p.
//!
//! Two departures from pbrt-v4, both for scale invariance (the Cornell box scaled 1e-6 ..
//! 1e6 must render the same): the distance is clamped below by the node's bounding-sphere
//! radius squared (pbrt compares a squared distance with a length), and the receiver's
//! cosine is signed (surfaces here reflect on one side of the shading normal; pbrt's
//! absolute value serves transmission too).

use glam::Vec3A;
use std::f32::consts::PI;

/// What the tree knows of one light or of a set of them (pbrt-v4's `LightBounds`).
#[derive(Debug, Clone, Copy)]
pub(crate) struct LightBounds {
    pub lo: Vec3A,
    pub hi: Vec3A,
    /// Unit axis of the cone holding every emitter's normal.
    pub axis: Vec3A,
    /// Cosine of the cone's half angle.
    pub cos_o: f32,
    /// Cosine of the angle beyond the normals up to which emitters emit.
    pub cos_e: f32,
    /// Luminance times area, relative to the whole tree's (f64 while building).
    pub power: f64,
}

/// The node as stored: bounds in f32, the power relative to the root's.
#[derive(Debug, Clone, Copy)]
struct Node {
    lo: [f32; 3],
    hi: [f32; 3],
    axis: [f32; 3],
    cos_o: f32,
    cos_e: f32,
    power: f32,
    /// Interior: the index of the second child (the first follows the node). Leaf:
    /// `LEAF`, the number of lights less one at `PAIR`, and where they start in `order`.
    child: u32,
}

const LEAF: u32 = 1 << 31;
/// A leaf of two lights.
const PAIR: u32 = 1 << 30;
const START: u32 = PAIR - 1;

/// Leaves hold one light, or two that touch and face the same way within this cosine
/// (a quad's two triangles): chosen between by power, they cost no importance bound.
/// On the Cornell box, whose light is one quad, the tree is then one leaf and costs
/// what power sampling does; with a bound per triangle it cost 14% more instructions.
const PAIR_COS: f32 = 0.95;

/// The tree, nodes in depth-first order, and each light's bit trail.
pub(crate) struct LightTree {
    nodes: Vec<Node>,
    /// Light indices, each leaf's together.
    order: Vec<u32>,
    /// By light, its probability within its leaf (power over the leaf's).
    in_leaf: Vec<f32>,
    trails: Vec<u64>,
    /// Seconds the build took (reported by the many-light example).
    pub build_seconds: f64,
}

/// cos(a - b) for angles a, b in [0, pi], clamped to 1 where a < b (pbrt-v4's
/// cosSubClamped): the cosine of the smallest angle the bounds allow.
#[inline]
fn cos_sub_clamped(sin_a: f32, cos_a: f32, sin_b: f32, cos_b: f32) -> f32 {
    if cos_a > cos_b {
        1.0
    } else {
        cos_a * cos_b + sin_a * sin_b
    }
}

/// sin(a - b), 0 where a < b.
#[inline]
fn sin_sub_clamped(sin_a: f32, cos_a: f32, sin_b: f32, cos_b: f32) -> f32 {
    if cos_a > cos_b {
        0.0
    } else {
        sin_a * cos_b - cos_a * sin_b
    }
}

#[inline]
fn safe_sqrt(x: f32) -> f32 {
    x.max(0.0).sqrt()
}

impl LightBounds {
    /// A one-sided emissive triangle.
    pub(crate) fn triangle(v: [Vec3A; 3], normal: Vec3A, power: f64) -> LightBounds {
        LightBounds {
            lo: v[0].min(v[1]).min(v[2]),
            hi: v[0].max(v[1]).max(v[2]),
            axis: normal,
            cos_o: 1.0,
            cos_e: 0.0,
            power,
        }
    }

    fn is_empty(&self) -> bool {
        self.lo.cmpgt(self.hi).any()
    }

    fn centroid(&self) -> Vec3A {
        0.5 * (self.lo + self.hi)
    }

    /// The bounds of both (pbrt-v4's `Union` of `LightBounds` and of `DirectionCone`).
    fn union(&self, b: &LightBounds) -> LightBounds {
        if self.is_empty() {
            return *b;
        }
        if b.is_empty() {
            return *self;
        }
        let (axis, cos_o) = cone_union(self.axis, self.cos_o, b.axis, b.cos_o);
        LightBounds {
            lo: self.lo.min(b.lo),
            hi: self.hi.max(b.hi),
            axis,
            cos_o,
            cos_e: self.cos_e.min(b.cos_e),
            power: self.power + b.power,
        }
    }

    /// Nothing: the identity of `union`.
    fn empty() -> LightBounds {
        LightBounds {
            lo: Vec3A::splat(f32::INFINITY),
            hi: Vec3A::splat(f32::NEG_INFINITY),
            axis: Vec3A::Z,
            cos_o: 1.0,
            cos_e: 1.0,
            power: 0.0,
        }
    }

    /// The split cost of a node with these bounds (pbrt-v4's `EvaluateCost`): power
    /// times the solid angle its cones sweep times its surface area, stretched by how
    /// thin it is along the split axis.
    fn cost(&self, axis: usize, extent: Vec3A) -> f64 {
        let theta_o = (self.cos_o as f64).clamp(-1.0, 1.0).acos();
        let theta_e = (self.cos_e as f64).clamp(-1.0, 1.0).acos();
        let theta_w = (theta_o + theta_e).min(std::f64::consts::PI);
        let sin_o = theta_o.sin();
        let m_omega = 2.0 * std::f64::consts::PI * (1.0 - theta_o.cos())
            + std::f64::consts::FRAC_PI_2
                * (2.0 * theta_w * sin_o - (theta_o - 2.0 * theta_w).cos() - 2.0 * theta_o * sin_o
                    + theta_o.cos());
        let d = (self.hi - self.lo).max(Vec3A::ZERO);
        let area =
            2.0 * (d.x as f64 * d.y as f64 + d.y as f64 * d.z as f64 + d.z as f64 * d.x as f64);
        let kr = if extent[axis] > 0.0 {
            (extent.max_element() / extent[axis]) as f64
        } else {
            1.0
        };
        // A flat or point-like node has no area; its power and cone still rank it.
        self.power * m_omega * kr * area.max(1e-30)
    }
}

/// The smallest cone (pbrt-v4's `DirectionCone::Union`) holding cones (a, cos_a) and
/// (b, cos_b); axes unit.
fn cone_union(a: Vec3A, cos_a: f32, b: Vec3A, cos_b: f32) -> (Vec3A, f32) {
    let theta_a = cos_a.clamp(-1.0, 1.0).acos();
    let theta_b = cos_b.clamp(-1.0, 1.0).acos();
    let theta_d = angle_between(a, b);
    if (theta_d + theta_b).min(PI) <= theta_a {
        return (a, cos_a);
    }
    if (theta_d + theta_a).min(PI) <= theta_b {
        return (b, cos_b);
    }
    let theta_o = 0.5 * (theta_a + theta_d + theta_b);
    if theta_o >= PI {
        return (a, -1.0);
    }
    let theta_r = theta_o - theta_a;
    let wr = a.cross(b);
    if wr.length_squared() == 0.0 {
        return (a, -1.0);
    }
    // Rodrigues: a turned by theta_r towards b, about a x b.
    let k = wr.normalize();
    let (s, c) = theta_r.sin_cos();
    let w = (a * c + k.cross(a) * s + k * k.dot(a) * (1.0 - c)).normalize();
    // Rounding in the angles may leave a's or b's edge a hair outside: widen by a few
    // ulps of angle (a wider cone only makes the bound looser, never the pdf wrong).
    (w, (theta_o + 1e-5).min(PI).cos())
}

/// The angle between unit vectors, accurate near 0 and pi (pbrt-v4's `AngleBetween`).
fn angle_between(a: Vec3A, b: Vec3A) -> f32 {
    if a.dot(b) < 0.0 {
        PI - 2.0 * ((a + b).length() / 2.0).min(1.0).asin()
    } else {
        2.0 * ((b - a).length() / 2.0).min(1.0).asin()
    }
}

impl Node {
    /// A bound of the light the node's emitters can send to a receiver at `p` whose
    /// surface reflects about `n` (pbrt-v4's `LightBounds::Importance`): zero only where
    /// no emitter can reach p's hemisphere from its front.
    #[inline]
    fn importance(&self, p: Vec3A, n: Vec3A) -> f32 {
        let lo = Vec3A::from(self.lo);
        let hi = Vec3A::from(self.hi);
        let pc = 0.5 * (lo + hi);
        let to_p = p - pc;
        let d2_centre = to_p.length_squared();
        let r2 = 0.25 * (hi - lo).length_squared();
        let d2 = d2_centre.max(r2);
        // Inside the bounding sphere every direction is possible: theta_b = pi.
        let (sin_b, cos_b) = if d2_centre < r2 {
            (0.0, -1.0)
        } else {
            let sin2 = r2 / d2_centre;
            (sin2.sqrt().min(1.0), safe_sqrt(1.0 - sin2))
        };
        let wi = if d2_centre > 0.0 {
            to_p / d2_centre.sqrt()
        } else {
            Vec3A::ZERO
        };
        let cos_w = Vec3A::from(self.axis).dot(wi);
        let sin_w = safe_sqrt(1.0 - cos_w * cos_w);
        let sin_o = safe_sqrt(1.0 - self.cos_o * self.cos_o);
        let cos_x = cos_sub_clamped(sin_w, cos_w, sin_o, self.cos_o);
        let sin_x = sin_sub_clamped(sin_w, cos_w, sin_o, self.cos_o);
        let cos_p = cos_sub_clamped(sin_x, cos_x, sin_b, cos_b);
        if cos_p <= self.cos_e {
            return 0.0;
        }
        let mut importance = self.power * cos_p / d2;
        if n != Vec3A::ZERO {
            // The receiver's cosine towards the node, at best.
            let cos_i = -wi.dot(n);
            let sin_i = safe_sqrt(1.0 - cos_i * cos_i);
            importance *= cos_sub_clamped(sin_i, cos_i, sin_b, cos_b).max(0.0);
        }
        importance
    }
}

impl LightTree {
    /// Builds the tree over `lights` (by light index); `None` for no lights. Binned
    /// splits on all three axes (12 bins, pbrt-v4's cost), so O(n log n); below a depth
    /// that leaves room for the rest, or where no split separates the centroids, a
    /// median split by centroid, which keeps every trail within 64 bits.
    pub(crate) fn build(lights: &[LightBounds]) -> Option<LightTree> {
        let t = std::time::Instant::now();
        if lights.is_empty() {
            return None;
        }
        assert!(
            lights.len() < (1 << 24),
            "a light tree holds fewer than 2^24 lights"
        );
        let total: f64 = lights.iter().map(|l| l.power).sum();
        let scale = if total > 0.0 && total.is_finite() {
            1.0 / total
        } else {
            1.0
        };
        let mut builder = Builder {
            lights,
            scale,
            nodes: Vec::with_capacity(2 * lights.len()),
            in_leaf: vec![1.0; lights.len()],
            trails: vec![0; lights.len()],
            // Median splits from here down need log2(n) more levels at most.
            median_depth: 63 - (usize::BITS - lights.len().leading_zeros()),
        };
        let mut order: Vec<u32> = (0..lights.len() as u32).collect();
        builder.build(&mut order, 0, 0, 0);
        Some(LightTree {
            nodes: builder.nodes,
            order,
            in_leaf: builder.in_leaf,
            trails: builder.trails,
            build_seconds: t.elapsed().as_secs_f64(),
        })
    }

    /// Bytes the tree holds.
    pub(crate) fn memory_bytes(&self) -> usize {
        self.nodes.len() * std::mem::size_of::<Node>() + self.trails.len() * (8 + 4 + 4)
    }

    /// Leaf `child`'s light for `u`, and its probability within the leaf.
    #[inline]
    fn in_leaf(&self, child: u32, u: f64) -> (usize, f32) {
        let start = (child & START) as usize;
        let first = self.order[start] as usize;
        if child & PAIR == 0 {
            return (first, 1.0);
        }
        let p = self.in_leaf[first];
        match u < p as f64 {
            true => (first, p),
            false => {
                let second = self.order[start + 1] as usize;
                (second, self.in_leaf[second])
            }
        }
    }

    /// Probability of the first child of interior node `i` (second at `second`).
    #[inline]
    fn first_probability(&self, i: usize, second: usize, p: Vec3A, n: Vec3A) -> f32 {
        let (a, b) = (&self.nodes[i + 1], &self.nodes[second]);
        let (ia, ib) = (a.importance(p, n), b.importance(p, n));
        let sum = ia + ib;
        if sum > 0.0 && sum.is_finite() {
            ia / sum
        } else {
            a.power / (a.power + b.power)
        }
    }

    /// A light for a receiver at `p` with normal `n` (zero: none), with its
    /// probability. `u` in [0, 1).
    ///
    /// `u` is an f64 and is rescaled in f64 at each level: a light `depth` levels down
    /// is chosen from the bits of `u` its path left, and an f32's 24 ran out in large
    /// trees. On 133,334 random lights (every 24-bit u enumerated, one receiver) the
    /// f32 descent drew lights off their pmf by 0.0014 in all (sum over lights), one of
    /// them 13x its pmf; 1,334 lights: under 0.0001, at most 3.5% off.
    #[inline]
    pub(crate) fn sample(&self, p: Vec3A, n: Vec3A, mut u: f64) -> (usize, f32) {
        let mut i = 0;
        let mut pmf = 1f32;
        loop {
            let node = &self.nodes[i];
            if node.child & LEAF != 0 {
                let (light, p) = self.in_leaf(node.child, u);
                return (light, pmf * p);
            }
            let second = node.child as usize;
            let p0 = self.first_probability(i, second, p, n);
            let q0 = p0 as f64;
            if u < q0 {
                u = (u / q0).min(1.0 - f64::EPSILON);
                pmf *= p0;
                i += 1;
            } else {
                u = ((u - q0) / (1.0 - q0)).min(1.0 - f64::EPSILON);
                pmf *= 1.0 - p0;
                i = second;
            }
        }
    }

    /// The probability with which `sample(p, n, u)` returns `light`: the same choices,
    /// replayed along its trail.
    #[inline]
    pub(crate) fn pmf(&self, p: Vec3A, n: Vec3A, light: usize) -> f32 {
        let mut trail = self.trails[light];
        let mut i = 0;
        let mut pmf = 1f32;
        loop {
            let node = &self.nodes[i];
            if node.child & LEAF != 0 {
                return pmf * self.in_leaf[light];
            }
            let second = node.child as usize;
            let p0 = self.first_probability(i, second, p, n);
            if trail & 1 == 0 {
                pmf *= p0;
                i += 1;
            } else {
                pmf *= 1.0 - p0;
                i = second;
            }
            trail >>= 1;
        }
    }
}

struct Builder<'a> {
    lights: &'a [LightBounds],
    /// 1 / total power: node powers are stored relative to the root's.
    scale: f64,
    nodes: Vec<Node>,
    in_leaf: Vec<f32>,
    trails: Vec<u64>,
    median_depth: u32,
}

const BINS: usize = 12;

impl Builder<'_> {
    /// Appends the subtree over `order` (light indices, from `start` in the whole
    /// order) at `depth`, whose lights' trails so far are `trail`; returns its bounds.
    fn build(&mut self, order: &mut [u32], start: usize, depth: u32, trail: u64) -> LightBounds {
        let at = self.nodes.len();
        if let [light] = order {
            let b = self.lights[*light as usize];
            self.trails[*light as usize] = trail;
            self.nodes.push(self.node(&b, start as u32 | LEAF));
            return b;
        }
        if let [l0, l1] = order {
            let (a, b) = (self.lights[*l0 as usize], self.lights[*l1 as usize]);
            let touch = a.lo.cmple(b.hi).all() && b.lo.cmple(a.hi).all();
            if touch && a.axis.dot(b.axis) >= PAIR_COS {
                let both = a.union(&b);
                let p0 = (a.power / both.power) as f32;
                // The second's is what the first leaves, so sampling realises both.
                for (l, p) in [(*l0, p0), (*l1, 1.0 - p0)] {
                    self.trails[l as usize] = trail;
                    self.in_leaf[l as usize] = p;
                }
                self.nodes
                    .push(self.node(&both, start as u32 | LEAF | PAIR));
                return both;
            }
        }
        self.nodes.push(self.node(&LightBounds::empty(), 0));
        let mid = self.split(order, depth);
        let (first, second) = order.split_at_mut(mid);
        let a = self.build(first, start, depth + 1, trail);
        let second_at = self.nodes.len() as u32;
        let b = self.build(second, start + mid, depth + 1, trail | (1 << depth));
        let bounds = a.union(&b);
        self.nodes[at] = self.node(&bounds, second_at);
        bounds
    }

    fn node(&self, b: &LightBounds, child: u32) -> Node {
        Node {
            lo: b.lo.to_array(),
            hi: b.hi.to_array(),
            axis: b.axis.to_array(),
            cos_o: b.cos_o,
            cos_e: b.cos_e,
            // Kept positive: a child of zero power would make the fallback 0 / 0.
            power: ((b.power * self.scale) as f32).max(f32::MIN_POSITIVE),
            child,
        }
    }

    /// Reorders `order` and returns where its second part starts (1 ..= len - 1).
    fn split(&self, order: &mut [u32], depth: u32) -> usize {
        let lights = self.lights;
        let centroid = |i: u32| lights[i as usize].centroid();
        let (mut clo, mut chi) = (Vec3A::splat(f32::INFINITY), Vec3A::splat(f32::NEG_INFINITY));
        let mut bounds = LightBounds::empty();
        for &i in order.iter() {
            clo = clo.min(centroid(i));
            chi = chi.max(centroid(i));
            bounds = bounds.union(&lights[i as usize]);
        }
        let extent = chi - clo;
        let median = |order: &mut [u32]| {
            let axis = extent.max_position();
            let mid = order.len() / 2;
            order.select_nth_unstable_by(mid, |&a, &b| {
                centroid(a)[axis]
                    .total_cmp(&centroid(b)[axis])
                    .then(a.cmp(&b))
            });
            mid
        };
        if depth >= self.median_depth || order.len() <= 2 || extent.max_element() <= 0.0 {
            return median(order);
        }
        let node_extent = (bounds.hi - bounds.lo).max(Vec3A::ZERO);
        let bin_of = |i: u32, axis: usize| {
            let f = (centroid(i)[axis] - clo[axis]) / extent[axis];
            ((f * BINS as f32) as usize).min(BINS - 1)
        };
        let mut best: Option<(f64, usize, usize)> = None;
        for axis in 0..3 {
            if extent[axis] <= 0.0 {
                continue;
            }
            let mut bins = [LightBounds::empty(); BINS];
            for &i in order.iter() {
                let k = bin_of(i, axis);
                bins[k] = bins[k].union(&lights[i as usize]);
            }
            // Costs of the splits after bin k: a sweep from each side.
            let mut below = [0f64; BINS - 1];
            let mut acc = LightBounds::empty();
            for k in 0..BINS - 1 {
                acc = acc.union(&bins[k]);
                below[k] = if acc.is_empty() {
                    f64::INFINITY
                } else {
                    acc.cost(axis, node_extent)
                };
            }
            let mut acc = LightBounds::empty();
            for k in (0..BINS - 1).rev() {
                acc = acc.union(&bins[k + 1]);
                if acc.is_empty() || below[k].is_infinite() {
                    continue;
                }
                let cost = below[k] + acc.cost(axis, node_extent);
                if best.is_none_or(|(c, _, _)| cost < c) {
                    best = Some((cost, axis, k));
                }
            }
        }
        let Some((_, axis, k)) = best else {
            return median(order);
        };
        // Stable partition: lights in bins 0..=k first.
        let (first, second): (Vec<u32>, Vec<u32>) =
            order.iter().partition(|&&i| bin_of(i, axis) <= k);
        let mid = first.len();
        if mid == 0 || mid == order.len() {
            return median(order);
        }
        order[..mid].copy_from_slice(&first);
        order[mid..].copy_from_slice(&second);
        mid
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::render::sampler::Rng;

    /// Random one-sided triangles of varied size, orientation and power in a box.
    fn random_lights(
        rng: &mut Rng,
        count: usize,
        spread: f32,
    ) -> (Vec<[Vec3A; 3]>, Vec<LightBounds>) {
        let mut r = || rng.next_f32();
        let mut tris = Vec::new();
        let mut bounds = Vec::new();
        for k in 0..count {
            let c = Vec3A::new(r() - 0.5, r() - 0.5, r() - 0.5) * spread;
            let size = 0.01 + 0.2 * r();
            let v = [0, 1, 2].map(|_| c + Vec3A::new(r() - 0.5, r() - 0.5, r() - 0.5) * size);
            let normal = (v[1] - v[0]).cross(v[2] - v[0]).normalize();
            let power = (0.1 + 10.0 * r() * r()) as f64;
            tris.push(v);
            bounds.push(LightBounds::triangle(v, normal, power));
            // Every third a quad: its second triangle, sharing an edge (a pair leaf).
            if k % 3 == 0 {
                let w = [v[0], v[2], v[0] + v[2] - v[1]];
                tris.push(w);
                bounds.push(LightBounds::triangle(w, normal, 0.3 * power));
            }
        }
        (tris, bounds)
    }

    fn random_unit(rng: &mut Rng) -> Vec3A {
        loop {
            let v = Vec3A::new(rng.next_f32(), rng.next_f32(), rng.next_f32()) * 2.0 - 1.0;
            let l = v.length_squared();
            if l > 1e-4 && l <= 1.0 {
                return v / l.sqrt();
            }
        }
    }

    /// The pmf over all lights sums to 1 from random receivers (inside the lights'
    /// box and far from it, with and without a normal), and is never negative.
    #[test]
    fn pmf_sums_to_one() {
        let mut rng = Rng::for_sample(3, 1, 4, 1);
        let (_, lights) = random_lights(&mut rng, 300, 4.0);
        let tree = LightTree::build(&lights).unwrap();
        for k in 0..200 {
            let p = Vec3A::new(rng.next_f32(), rng.next_f32(), rng.next_f32()) * 2.0 - 1.0;
            let p = p * if k % 2 == 0 { 3.0 } else { 40.0 };
            let n = if k % 5 == 0 {
                Vec3A::ZERO
            } else {
                random_unit(&mut rng)
            };
            let sum: f64 = (0..lights.len()).map(|l| tree.pmf(p, n, l) as f64).sum();
            assert!((sum - 1.0).abs() < 1e-4, "sum {sum} at {p} n {n}");
        }
    }

    /// The probability `pmf` reports is the one `sample` realises: counts of a small
    /// tree's choices against the pmf, by chi-square, from a few receivers; and `sample`
    /// returns the very bits `pmf` does.
    #[test]
    fn sampling_frequencies_match_pmf() {
        let mut rng = Rng::for_sample(5, 9, 2, 6);
        let (_, lights) = random_lights(&mut rng, 24, 3.0);
        let tree = LightTree::build(&lights).unwrap();
        let pairs = tree
            .nodes
            .iter()
            .filter(|n| n.child & (LEAF | PAIR) == LEAF | PAIR);
        assert!(pairs.count() >= 4, "the quads make pair leaves");
        for _ in 0..6 {
            let p = (Vec3A::new(rng.next_f32(), rng.next_f32(), rng.next_f32()) * 2.0 - 1.0) * 3.0;
            let n = random_unit(&mut rng);
            let draws = 200_000;
            let mut counts = vec![0u64; lights.len()];
            for _ in 0..draws {
                let (l, pmf) = tree.sample(p, n, rng.next_f64());
                assert_eq!(pmf.to_bits(), tree.pmf(p, n, l).to_bits());
                assert!(pmf > 0.0);
                counts[l] += 1;
            }
            let mut chi2 = 0.0;
            let mut dof = 0;
            for (l, &c) in counts.iter().enumerate() {
                let expected = tree.pmf(p, n, l) as f64 * draws as f64;
                if expected == 0.0 {
                    assert_eq!(c, 0, "light {l} of pmf 0 drawn");
                    continue;
                }
                chi2 += (c as f64 - expected).powi(2) / expected;
                dof += 1;
            }
            // Beyond the chi-square's 99.99th percentile for the < 32 degrees of freedom
            // (about 66), far below what a wrong pmf gives at 2e5 draws.
            assert!(chi2 < 75.0, "chi2 {chi2} with {dof} bins at {p}");
        }
    }

    /// The importance bound is conservative: a node whose bound is zero holds no
    /// triangle that sends light to the receiver (front side, in its hemisphere).
    #[test]
    fn zero_importance_means_no_light() {
        let mut rng = Rng::for_sample(8, 2, 2, 8);
        let (tris, lights) = random_lights(&mut rng, 200, 6.0);
        let tree = LightTree::build(&lights).unwrap();
        for _ in 0..300 {
            let p = (Vec3A::new(rng.next_f32(), rng.next_f32(), rng.next_f32()) * 2.0 - 1.0) * 5.0;
            let n = random_unit(&mut rng);
            for (l, tri) in tris.iter().enumerate() {
                if tree.pmf(p, n, l) > 0.0 {
                    continue;
                }
                // Corners and centre of the triangle: none may face p within n's side.
                let c = (tri[0] + tri[1] + tri[2]) / 3.0;
                for q in [tri[0], tri[1], tri[2], c] {
                    let w = (q - p).normalize();
                    let lit = w.dot(n) > 1e-3 && -w.dot(lights[l].axis) > 1e-3;
                    assert!(!lit, "light {l} of pmf 0 reaches {p} (n {n})");
                }
            }
        }
    }

    /// Scaling the lights and the receiver together leaves the pmf as it was (to
    /// rounding): the bounds have no absolute length in them.
    #[test]
    fn pmf_is_scale_invariant() {
        let mut rng = Rng::for_sample(2, 2, 7, 7);
        let (tris, _) = random_lights(&mut rng, 50, 2.0);
        let build = |s: f32| {
            let b: Vec<LightBounds> = tris
                .iter()
                .map(|t| {
                    let v = t.map(|x| x * s);
                    let n = (v[1] - v[0]).cross(v[2] - v[0]).normalize();
                    let area = 0.5 * (v[1] - v[0]).cross(v[2] - v[0]).length() as f64;
                    LightBounds::triangle(v, n, area)
                })
                .collect();
            LightTree::build(&b).unwrap()
        };
        let base = build(1.0);
        let p = Vec3A::new(0.3, -2.5, 0.7);
        let n = Vec3A::new(0.1, 1.0, 0.2).normalize();
        for s in [1e-6f32, 1e-3, 1e3, 1e6] {
            let t = build(s);
            for l in 0..tris.len() {
                let (a, b) = (base.pmf(p, n, l), t.pmf(p * s, n, l));
                assert!(
                    (a - b).abs() <= 1e-3 * a.max(1e-6),
                    "scale {s} light {l}: {a} vs {b}"
                );
            }
        }
    }

    /// Many lights at one point, and a tree of one light: the build ends, trails fit.
    #[test]
    fn degenerate_sets_build() {
        let v = [Vec3A::ZERO, Vec3A::X * 1e-3, Vec3A::Y * 1e-3];
        let same = vec![LightBounds::triangle(v, Vec3A::Z, 1.0); 5000];
        let tree = LightTree::build(&same).unwrap();
        let sum: f64 = (0..same.len())
            .map(|l| tree.pmf(Vec3A::Z, -Vec3A::Z, l) as f64)
            .sum();
        assert!((sum - 1.0).abs() < 1e-3);
        let one = LightTree::build(&same[..1]).unwrap();
        assert_eq!(one.sample(Vec3A::Z, Vec3A::ZERO, 0.5), (0, 1.0));
    }
}
