//! Ray queries over an obvhs CWBVH: closest hit, and an early-exit occlusion test (the
//! semantics of obvhs' `ray_traverse` and `ray_traverse_miss`). The BVH and its child
//! order are obvhs'. Occlusion walks it in obvhs' `traverse!` loop (Ylitie et al. 2017's
//! order by the ray's octant) written out here with our kernels in it ([`traverse`]);
//! closest hits walk it nearest entry first, as Embree does, dropping what lies behind
//! the nearest hit found ([`traverse_nearest_first`], which says why the two differ).
//!
//! A shadow ray to an infinite light (the sky, the sun) walks the far children first
//! ([`Order::FarFirst`], chosen in [`occluded`]): in an interior such a ray is nearly
//! always blocked (96% of the living room's), by the room's shell at its far end, while
//! its near end is the surface it leaves and that surface's neighbours, which rarely
//! block it. Near first it searched that neighbourhood before reaching the shell. The
//! answers are the same (any blocker blocks), so the images are the same bytes. On the
//! living room's own shadow rays (`bench_render --own-rays`) this made them about 1.4x
//! faster; shadow rays to lights at a finite distance keep the near-first order.
//!
//! Nodes are obvhs' with their child boxes decoded ([`Nodes`]): 224 bytes a node instead of
//! 80, for a node test that is six loads and six FMAs where the quantised one also
//! converted 48 bytes to floats and rescaled its ray per node. On the living room and
//! the street that was about 10% more samples/s (the figures are in [`Nodes`]).
//!
//! Why not call obvhs' functions: profiling the Cornell box put half the render time in
//! them: per-byte decoding of each node's child boxes four at a time, a bit-by-bit loop
//! over hit children, one triangle per closure call, and a 32-entry stack zeroed for
//! every ray. Here, with AVX2, all eight children of a node are tested at once and their
//! hit bits gathered without a branch, the triangles of a node's hit leaves (consecutive
//! BVH slots) are tested eight at a time from a structure-of-arrays copy, and the stack
//! is left uninitialised (only pushed entries are read) with the loop state in registers.
//!
//! A pixel's camera rays (up to [`PACKET`], all from the camera at the local origin) are
//! walked together ([`closest_hits_from_origin`]): one node test for all of them, with the
//! interval of their inverse directions, and each hit leaf's triangles tested per ray. On
//! the living room a packet of 16 visits 6.9 nodes and 1.9 leaf groups where its rays one
//! by one visit 6.0 and 1.2 each (counted, 2026-12-25). Incoherent rays (bounces, shadow
//! rays) stay single: their directions span the hemisphere.
//!
//! A ray's setup has no branch on its direction: the planes it meets first on each axis
//! ([`Planes`]) and the watertight test's axis order ([`Shear`]) are looked up by the
//! direction's signs and by the order of its magnitudes. Rays of a small set visit few
//! nodes, so their setup counts: on the Cornell box the branches it replaced were 25% of
//! the render's simulated mispredictions (cachegrind, 10.5M -> 7.9M at 4 spp, the
//! random-segment benchmark included) and its instructions fell 5.5% (callgrind, 16 spp:
//! 5.651e9 -> 5.342e9 in `render_row`); the render ran 1.055x (`bench_pair.py builds`, one
//! thread, eight rounds, seven of them 1.05x to 1.07x) and the living room 1.048x (six
//! rounds, 0.99x to 1.12x; instructions -2.7% at 1 spp), the images the same bytes
//! (2026-12-25, fourth session).
//!
//! The triangle test is watertight (Woop, Benthin and Wald 2013, as pbrt-v4's): a ray
//! through the edge two triangles share hits at least one of them. Moller-Trumbore, which
//! this replaced, let 7% of rays aimed at a turned box's edges through, and light into a
//! sealed room. The hit's barycentrics come out of the test, so the caller doesn't
//! recompute them. Without AVX2 (a build for an older CPU) the same tests run one lane
//! and one child at a time, without FMA.
//!
//! Tried here and not kept, each built side by side with this code and run one thread
//! each, alternating (`python3 tests/tools/bench_pair.py builds A B`: `bench_render
//! --only living-room --runs 3 --threads 1`, four rounds, AMD EPYC Zen 1 VM,
//! 2026-12-22); the figure is the median ratio of samples/s:
//! - The shadow ray of each bounce traversed together with the ray to the next surface,
//!   the two walks taking turns a node at a time (with the next node prefetched) so that
//!   their waits on memory overlap: 0.98x. Node loads are only about a tenth of the
//!   traversal's time; the rest is instructions and branches, which interleaving does not
//!   remove and whose prediction it disturbs.
//! - Push and pop as selects instead of branches (cachegrind's branch simulation put
//!   about half of the traversal's mispredictions on them): 0.97x to 0.98x; 20% more
//!   instructions for 22% fewer simulated mispredictions, and the real predictor misses
//!   fewer than the simulated one.
//! - Per-child leaf bits decoded into the node and a table for the inner children's
//!   priority order, in place of decoding meta bytes per test: 1.00x.
//! - Fat LTO with one codegen unit: 1.00x.
//! - One traversal per ray octant (`traverse::<SIGNS>`, eight copies, near and far
//!   planes and the octant code as constants instead of six row offsets the loop spills):
//!   0.945x, with 2.5% more instructions (callgrind) and eight times the code.
//! - Prefetching the next node (its first line, or all four) before a node's triangle
//!   tests, so that its load overlaps them: 0.99x and 1.00x.
//! - Test groups out of line (`#[inline(never)]`, so that the node loop keeps its ray
//!   in registers): 0.98x.
//!
//! Tried on 2026-12-22 (second session), the same way, with callgrind's count
//! (`--toggle-collect='*FnMut*call_mut*' bench_render --only living-room --runs 1 --spp 1
//! --threads 1`: 1.340e9 instructions for this code) and cachegrind's simulated
//! mispredictions (`--branch-sim=yes`, whole process: 35.8M here). Each cut
//! instructions and none ran faster: this loop is bound by its chain of dependent loads
//! and its mispredictions, not its instruction count.
//! - Embree's order: nodes with plain child indices (256 bytes), a node's entered inner
//!   children sorted by entry distance (one entered without the stack, two compared,
//!   more pushed and insertion-sorted), each stack entry with its distance so that one
//!   behind a hit found meanwhile is dropped unloaded: 7.5% fewer instructions
//!   (1.240e9), 6% fewer node visits, 3M more mispredictions (the branches on how many
//!   children were entered); 0.955x (ten rounds).
//! - The same with the order of this code (obvhs' octant rule) and no branch on the
//!   count: all entered inner children pushed at once (a 256-entry table of lane
//!   indices, two permutes, two 32-byte stores), the top popped: 1.225e9 instructions,
//!   0.955x; with the nearest taken from the register instead of popped, 0.968x. The
//!   permutes and the store-to-load trip lengthen the chain from one node to the next.
//! - Collapsing nodes: an inner child whose children are leaves of at most eight
//!   triangles together becomes one leaf of its parent (one block test instead of a node
//!   test and then a block test; per-child leaf bits in the node, leaves placed so that
//!   none crosses a block): 30% fewer nodes on the living room but only 4% fewer node
//!   visits (such nodes are rarely reached), 2% fewer instructions (1.314e9); 1.011x,
//!   0.958x and 0.995x (eighteen rounds), the street 1.012x.
//!
//! Tried on 2026-12-24 on an AMD Zen 5 VM (AVX-512), with `bench_render --traversal`
//! (2^20 random segments in the set's box) as the judge:
//! - Two rays' walks in one loop, a node of each in turn (the loop body as a `Walk`
//!   state's step), so that one ray's node load and mispredictions overlap the other's
//!   work: 7.33 against 7.45 M closest hits/s on the living room, one thread (another
//!   build of it 8.05 against 7.75); no gain on this wider core either.
//! - The build for `-C target-cpu=native` (AVX-512 and its 32 vector registers: this loop
//!   spills its broadcast ray to the stack under AVX2's 16): 1.006x the whole render.
//! - The inner children's hit bits taken off the OR-reduction (the entered lanes permuted
//!   by the octant and one `movemask`), to shorten the chain from one node to the next:
//!   0.96x closest hits, 0.93x shadow rays.
//! - obvhs' quantised 80-byte nodes in place of the decoded ones (the whole living room's
//!   nodes, 1.0 MiB, then fit a Zen 5 core's 1 MiB L2): closest hits 0.95x, shadow rays
//!   0.93x on the living room, 0.93x and 0.90x on the street. The same rays each traced
//!   eight times in a row (every node and triangle in cache) ran 1.5x to 1.7x faster:
//!   memory is about a third of this loop's time, and the decode costs more than a
//!   smaller tree saves.
//! - Embree's nearest-first order for closest hits only (kept: [`traverse_nearest_first`]);
//!   in it, two entered children compared directly (the far one pushed, the near one
//!   taken without the stack): within noise (closest hits 1.00x and 1.00x, 1.01x and
//!   0.96x on the living room and the street).
//! - A last-blocker cache for shadow rays (each pixel's samples first test the triangle
//!   that last blocked one of them, deterministic since a pixel's samples run in order on
//!   one thread): it answered 0.85% of the living room's shadow rays, 1.4% of the
//!   street's and 5.6% of the Cornell box's, too few to pay for itself.
//!
//! Tried on 2026-12-24 (second session, same VM), judged by `bench_pair.py builds` (one
//! thread each, four rounds) unless said:
//! - Nearest-first prefetching every cache line of each child it pushes, whose loads
//!   then overlap the walk of the nearest child's subtree: closest hits on the segments
//!   (`--traversal`, one thread, two alternations) 8.06 -> 8.26 M rays/s on the living
//!   room, 9.59 -> 9.76 on the street; the render side by side 1.013x and 1.007x on the
//!   living room (four and six rounds), 0.997x and 1.07x on the street, 0.993x on the
//!   Cornell box. But against Mitsuba, alternating, each set twice (three rounds each),
//!   the build with it was the lower in all six (living room 0.880x and 0.858x against
//!   0.890x and 0.878x, street 1.142x and 1.156x against 1.164x and 1.183x, Cornell box
//!   1.009x and 1.007x against 1.016x and 1.015x), and both threads alternating alone
//!   showed no difference in the noise (+-5%). Not kept: no gain that holds.
//! - The same prefetch in the octant walk (shadow rays): the living room's shadow rays
//!   1.017x, the street's 0.935x (`--traversal`); a shadow ray that finds its blocker
//!   early leaves the loads unused.
//! - Nearest-first for shadow rays after all, since the render's are not the random
//!   segments' (96.6% of the living room's first-bounce shadow rays are blocked, against
//!   36% of the segments): the render 0.997x on the living room, 1.013x on the street.
//! - Each camera ray testing first the triangle the pixel's previous sample hit (the
//!   pixel-centre depth ray, moved first, seeding it), its hit bounding the walk: 76% of
//!   the living room's camera rays hit that triangle (98% of the Cornell box's), yet the
//!   render ran 1.001x on the living room, 0.994x on the street, 0.973x on the Cornell
//!   box. Camera rays are a seventh of the rays and nearest-first already finds their
//!   hit early.
//! - Each first-bounce shadow ray testing first the triangle that blocked the pixel's
//!   previous sample's: 3.0% of the living room's were blocked by it (3.5% street, 57%
//!   Cornell box). Those rays' directions follow the sky's importance and are
//!   incoherent: the mean cosine between a sample's and the previous sample's is 0.43,
//!   and 1.5% lie within 8 degrees. Packets of a pixel's samples would share little
//!   beyond the camera ray. (Wrong: counted later, they do share nodes. A packet walk of
//!   them still lost: the third session of 2026-12-25, below.)
//!
//! Tried on 2026-12-25 (Zen 5 VM), judged by the time `perf record -e cpu-clock` puts in
//! each query (`bench_render --only living-room --runs 3 --threads 1`, alternating):
//! - Shadow rays tested first against a small BVH of the set's 256 largest triangles
//!   (walls, floor, ceiling), the whole BVH only if those let the ray through: the same
//!   answers, so the same images. It answered 75% of the living room's shadow rays (512
//!   triangles: 85%), and their time fell by 12% to 18%, 2.5% of the render; on the
//!   street it answered a third and gained nothing. Not kept: too little for a second
//!   tree. Large triangles already sit near the root, where every walk meets them.
//! - The same subset's closest hit as the bound of the full walk (its tmax, raised by a
//!   relative 1e-4: with an origin at 2.8e5 and a direction component of 0.09, a box's
//!   entry distance is off by 0.25 units, and a bound at the hit itself lost it): closest
//!   hits took 50% longer. Large triangles' boxes overlap each other; every ray walks most
//!   of the small tree.
//!
//! Tried on 2026-12-25 (third session, same VM), each against this code on the living
//! room unless said:
//! - A pixel's paths' bounce rays at one depth walked as one packet, each ray with its own
//!   origin: each node loaded and its entered children ordered once for the rays that
//!   enter it, each ray testing the node's eight boxes as it does alone, a node entered by
//!   few rays left to their own walks. On the living room's 3.37M own bounce rays
//!   (`bench_render --own-rays`, grouped by pixel and depth: 12.6 rays a group) the
//!   answers were the same as single rays' and the speed 0.77x to 0.80x theirs (switching
//!   to single walks at 1, 3, 6 or 10 rays). Nodes are shared: counted, a group visits 27%
//!   (first bounce) to 53% (fourth and later) as many distinct nodes as its rays' visits
//!   one by one (shadow rays: 45% to 61%). But each ray's box tests remain, and the
//!   packet's order carries a ray into nodes before its own nearest hit has shortened it.
//!   Embree's packets gain on these rays (below) testing one box against 16 rays in one
//!   AVX-512 instruction; here a node test is already eight boxes against one ray in one
//!   AVX2 instruction, so a packet saves only a node's load and ordering. (The prototype:
//!   branch `packet-walk-exp`, not merged.)
//! - Where the visits are (counted): closest hits 7.2 nodes a ray (by tree depth from
//!   the root: 1.0, 2.10, 1.75, 1.04, 0.68, 0.42, 0.16, then 0.05 deeper), shadow rays
//!   4.2 (1.0, 1.22, 1.05, 0.53, 0.25, 0.12, then 0.04).
//! - The last-blocker cache again, now with the whole block of eight slots that held the
//!   blocker tested first, one per path depth: `Geometry::occluded_where` traced 13% more
//!   instructions on the living room (2.42e8 -> 2.73e8, callgrind, 2 spp) and 7% more on
//!   the Cornell box (6.08e8 -> 6.51e8, 4 spp), where 77% of blocked rays are blocked by
//!   the remembered block: the walks it saves were short already.
//! - The Cornell box's triangle blocks all tested, without the tree (as a set that small
//!   might be): 37% more instructions in shadow rays (6.19e8 -> 8.47e8) and 16% more in
//!   closest hits (5.76e8 -> 6.70e8); even for 36 triangles the tree skips most blocks.
//! - Profile-guided optimisation (`-Cprofile-generate` on the Cornell box, the living room
//!   and the street, then `-Cprofile-use`): 0.949x (`bench_pair.py builds`, four rounds).
//!
//! Against Embree on the same segments (Mitsuba 3's `ray_intersect_preliminary` and
//! `ray_test`, `tests/tools/bench_mitsuba.py --traversal`), both on two threads, this
//! traversal (before the nearest-first order) is at 0.83x on closest hits and 0.67x on
//! shadow rays on the living room, 0.79x and 0.77x on the street, 1.30x and 0.98x on the
//! Cornell box.
//!
//! Against Embree on the render's own rays (`bench_render --own-rays DIR`, then
//! `bench_mitsuba.py --rays DIR/living-room.rays`; 2026-12-25, Zen 5 VM, one thread,
//! three rounds alternating the build before the far-first order, this build and
//! Mitsuba, medians): the living room's 3.37M bounce rays ran at 4.1 M rays/s before, 3.7
//! now (the same code: noise; with the runs in the other order 1.10x and 0.98x) and 5.1 in
//! Mitsuba's Embree, its 2.11M shadow rays at 5.2, 6.8 and 9.3. Mitsuba's
//! Embree (3.13, BVH8 with spatial splits, 16-ray packets that fall back to single rays)
//! tests triangles with Moller-Trumbore, which is not watertight. Debian's Embree 3.13.5
//! called directly on the same rays in local coordinates (an experiment, not committed),
//! one ray at a time: closest hits 1.06x this code's, shadow rays 1.44x; in its robust
//! (watertight) mode 0.90x and 1.28x; with 16-ray packets 1.22x and 1.75x, robust 0.97x
//! and 1.55x. So closest hits are at a watertight Embree's speed, and shadow rays were
//! where this traversal fell behind.

use glam::{Vec3A, Vec3Swizzles};
use obvhs::cwbvh::CwBvh;
use obvhs::cwbvh::node::CwBvhNode;
use obvhs::ray::Ray;

/// The BVH's nodes as traversal reads them: obvhs' CWBVH nodes with the eight child boxes
/// decoded to f32 planes, rounded outwards so that each decoded box contains the
/// quantised one (which contains the child).
///
/// Why decoded: a quantised node (80 bytes) costs its test 12 conversions of bytes to
/// floats and a per-node rescaling of the ray. Decoded nodes are 2.8x larger (the living
/// room's 13,470 nodes: 1.0 -> 2.9 MiB; the 1.31M-triangle sphere field's BVH and
/// triangle data: 165 -> 179 MiB) and still faster: the two builds side by side, one
/// thread each, in both start orders (`bench_render --only living-room --runs 3 --threads
/// 1`, AMD EPYC VM, 2026-12-22), the living room ran about 10% faster (six rounds, ratios
/// 1.03 to 1.11), and the street as much (four rounds, 1.08 to 1.13). Obvhs' quantised
/// layout saves bandwidth, which GPUs are short of; on these CPUs the test's
/// instructions cost more than the larger nodes' loads.
pub(crate) struct Nodes(Vec<Node>);

#[derive(Clone, Copy)]
#[repr(C, align(32))]
struct Node {
    child_base_idx: u32,
    primitive_base_idx: u32,
    /// obvhs' per-child meta bytes: 0 for an empty slot; for an inner child
    /// 0b001_11xxx (24 + its slot); for a leaf its triangle count in unary above bit 5
    /// and its first triangle's offset below.
    child_meta: [u8; 8],
    imask: u8,
    _pad: [u8; 15],
    /// min x, max x, min y, max y, min z, max z of the eight children.
    planes: [[f32; 8]; 6],
}

impl Nodes {
    pub(crate) fn new(bvh: &CwBvh) -> Nodes {
        let nodes: Vec<Node> = bvh.nodes.iter().map(Node::decode).collect();
        // Checked once here so that traversal can index without a check per node: a
        // node's inner children are the `imask.count_ones()` nodes from its child base.
        for n in &nodes {
            let end = n.child_base_idx as usize + n.imask.count_ones() as usize;
            assert!(
                n.imask == 0 || end <= nodes.len(),
                "BVH child index out of range"
            );
        }
        Nodes(nodes)
    }

    pub(crate) fn memory_bytes(&self) -> usize {
        self.0.len() * size_of::<Node>()
    }

    /// Moves each node's leaf triangles (consecutive slots from its primitive base) so
    /// that a run of at most eight lies in one block of eight slots, and a longer one
    /// starts a block; returns, by new slot, the old slot it holds (None: padding, never
    /// tested). Short runs fill the fullest block that still has room at its end.
    fn align_leaf_runs(&mut self) -> Vec<Option<u32>> {
        let mut order: Vec<Option<u32>> = Vec::new();
        // open[f]: blocks whose last f lanes are free.
        let mut open: [Vec<usize>; LANES] = Default::default();
        for n in &mut self.0 {
            // The run's end: the furthest leaf child's offset plus its count, read from
            // the meta bytes as `Node::child_meta` describes them.
            let run = (0..8)
                .filter(|&i| n.imask & (1 << i) == 0 && n.child_meta[i] != 0)
                .map(|i| {
                    let m = n.child_meta[i] as u32;
                    (m & 0b11111) + (m >> 5).count_ones()
                })
                .max()
                .unwrap_or(0) as usize;
            if run == 0 {
                continue;
            }
            let old = n.primitive_base_idx;
            let fit = (run..LANES).find(|&f| !open[f].is_empty());
            let start = match fit {
                Some(f) if run < LANES => {
                    let b = open[f].pop().unwrap();
                    if f > run {
                        open[f - run].push(b);
                    }
                    b * LANES + (LANES - f)
                }
                _ => {
                    let start = order.len();
                    let blocks = run.div_ceil(LANES);
                    order.resize(start + blocks * LANES, None);
                    let free = blocks * LANES - run;
                    if free > 0 {
                        open[free].push(start / LANES + blocks - 1);
                    }
                    start
                }
            };
            n.primitive_base_idx = start as u32;
            for k in 0..run {
                order[start + k] = Some(old + k as u32);
            }
        }
        order
    }
}

impl Node {
    fn decode(n: &CwBvhNode) -> Node {
        let e = n.compute_extent();
        // p + q e in f64 is exact (q < 256, e a power of two); its f32 rounding is moved
        // outwards when it went inwards.
        let plane = |p: f32, q: u8, e: f32, max: bool| {
            let exact = p as f64 + q as f64 * e as f64;
            let f = exact as f32;
            match (max, (f as f64).partial_cmp(&exact)) {
                (true, Some(std::cmp::Ordering::Less)) => f.next_up(),
                (false, Some(std::cmp::Ordering::Greater)) => f.next_down(),
                _ => f,
            }
        };
        let rows = [
            (n.p.x, &n.child_min_x, e.x, false),
            (n.p.x, &n.child_max_x, e.x, true),
            (n.p.y, &n.child_min_y, e.y, false),
            (n.p.y, &n.child_max_y, e.y, true),
            (n.p.z, &n.child_min_z, e.z, false),
            (n.p.z, &n.child_max_z, e.z, true),
        ];
        let planes = rows.map(|(p, q, e, max)| q.map(|q| plane(p, q, e, max)));
        Node {
            child_base_idx: n.child_base_idx,
            primitive_base_idx: n.primitive_base_idx,
            child_meta: n.child_meta,
            imask: n.imask,
            _pad: [0; 15],
            planes,
        }
    }
}

/// A ray for the queries below; `inv_direction` as obvhs' `Ray::new` makes it (components
/// within f32::EPSILON of zero get +-1/EPSILON, so boxes never see inf * 0), in one
/// vector division instead of three scalar ones.
///
/// The sign of a tiny component's inverse is that of `d < 0.0`, as every node test
/// (`Planes::new`, obvhs' own) picks a ray's near and far planes: a -0.0 component gets
/// +1/EPSILON. With `copysign` (obvhs' `safe_inverse` uses `signum`, the same for -0.0)
/// it got -1/EPSILON, its slabs came out inverted and the ray entered no box and hit
/// nothing: a constant sky's light sample straight up is (-0.0, 0.0, 1.0) (r = 0 times a
/// negative cosine), and it saw the sky through the ceiling of a sealed room.
#[inline(always)]
pub(crate) fn ray(origin: Vec3A, direction: Vec3A, tmin: f32, tmax: f32) -> Ray {
    let tiny = direction.abs().cmple(Vec3A::splat(f32::EPSILON));
    let big = Vec3A::splat(1.0 / f32::EPSILON);
    let inv_direction = Vec3A::select(
        tiny,
        Vec3A::select(direction.cmplt(Vec3A::ZERO), -big, big),
        Vec3A::ONE / direction,
    );
    Ray {
        origin,
        direction,
        inv_direction,
        tmin,
        tmax,
    }
}

/// obvhs' ray octant code (`ray_get_octant_inv4`): a byte per child slot, 4/2/1 for
/// x/y/z not negative; it mirrors child slots so near children come first.
#[inline(always)]
fn octant_inv4(direction: Vec3A) -> u32 {
    const OCTANT: [u32; 8] = {
        let mut t = [0u32; 8];
        let mut m = 0;
        while m < 8 {
            let x = if m & 1 == 0 { 4 } else { 0 };
            let y = if m & 2 == 0 { 2 } else { 0 };
            let z = if m & 4 == 0 { 1 } else { 0 };
            t[m] = (x | y | z) * 0x01010101;
            m += 1;
        }
        t
    };
    OCTANT[negative_axes(direction)]
}

/// Bit k set where component k of `d` is below zero (-0.0 is not, as [`ray`] signs the
/// inverse of a zero component): the index of the tables a ray's setup looks up by sign.
#[inline(always)]
fn negative_axes(d: Vec3A) -> usize {
    d.cmplt(Vec3A::ZERO).bitmask() as usize
}

/// Rows of `Node::planes` a ray meets first and last on each axis (x near, x far, y near,
/// ...): the min planes unless the ray runs backwards. Chosen once per ray, so the node
/// test has no branch on the direction.
struct Planes([usize; 6]);

impl Planes {
    /// By `d < 0.0` ([`negative_axes`]): looked up by the three signs (one vector
    /// compare), which traces about five instructions a ray fewer
    /// than picking each axis's pair apart (callgrind, the Cornell box).
    #[inline(always)]
    fn new(d: Vec3A) -> Planes {
        const BY_SIGNS: [[usize; 6]; 8] = {
            let mut rows = [[0; 6]; 8];
            let mut signs = 0;
            while signs < 8 {
                let mut axis = 0;
                while axis < 3 {
                    // The min plane is row 2 axis, the max the next.
                    let negative = (signs >> axis) & 1;
                    rows[signs][2 * axis] = 2 * axis + negative;
                    rows[signs][2 * axis + 1] = 2 * axis + 1 - negative;
                    axis += 1;
                }
                signs += 1;
            }
            rows
        };
        Planes(BY_SIGNS[negative_axes(d)])
    }
}

/// What a visit to a node's triangles decided.
enum Visit {
    /// Go on, with this (possibly shortened) end of the ray.
    Continue(f32),
    Stop,
}

/// The order in which [`traverse`] takes a node's entered inner children.
#[derive(Clone, Copy)]
enum Order {
    /// Nearest first by the ray's octant (obvhs' order).
    NearFirst,
    /// Farthest first: the octant of the reversed ray.
    FarFirst,
}

/// Walks the nodes the ray [ray.tmin, tmax] enters, a node's inner children in `order`,
/// and hands each node's hit-leaf triangles to `triangles(base_slot, mask, tmax)`: the
/// slots `base_slot + i` for the set bits i of `mask`.
///
/// A group is (base index, bits): for nodes, the child base and the hit inner children
/// in bits 24..32 (by priority) over the node's inner-child mask in bits 0..8; for
/// triangles, the first slot and one bit per triangle.
#[inline(always)]
fn traverse(
    bvh: &Nodes,
    ray: &Ray,
    order: Order,
    mut triangles: impl FnMut(u32, u32, f32) -> Visit,
) {
    const STACK: usize = 32;
    if bvh.0.is_empty() {
        return;
    }
    // Any octant code permutes the children consistently (a child's bit and its slot are
    // both mapped through it), so the reversed ray's simply reverses the priority.
    let oct_inv4 = octant_inv4(match order {
        Order::NearFirst => ray.direction,
        Order::FarFirst => -ray.direction,
    });
    let planes = Planes::new(ray.direction);
    // A plane x is met at t = (x - origin) / d = x inv + (-origin inv): one FMA.
    let inv = ray.inv_direction;
    let origin_inv = -(ray.origin * inv);
    let mut tmax = ray.tmax;
    // Only entries below `depth` are ever read, and each was written by a push first.
    let mut stack = [std::mem::MaybeUninit::<(u32, u32)>::uninit(); STACK];
    let mut depth = 0usize;
    let mut nodes: (u32, u32) = (0, 0x8000_0000);
    loop {
        let mut tris: (u32, u32) = (0, 0);
        if nodes.1 & 0xff00_0000 != 0 {
            let hits = nodes.1;
            let child_bit = 31 - hits.leading_zeros();
            nodes.1 &= !(1 << child_bit);
            if nodes.1 & 0xff00_0000 != 0 {
                // A BVH8 deep enough to overflow would be degenerate; obvhs clamps the
                // same way.
                stack[depth.min(STACK - 1)].write(nodes);
                depth = (depth + 1).min(STACK);
            }
            let slot = (child_bit - 24) ^ (oct_inv4 & 0xff);
            let inner_before = (hits & !(u32::MAX << slot)).count_ones();
            // SAFETY: below bit 24 `hits` holds the parent's `imask`, so `inner_before`
            // counts its inner children in slots below this inner child's: less than
            // `imask.count_ones()`, and `Nodes::new` checked that the child base plus
            // that count is in range. (The root's group is (0, bit 31): index 0, and
            // the BVH is not empty.)
            let node = unsafe { bvh.0.get_unchecked((nodes.0 + inner_before) as usize) };
            let hitmask = node_hits(node, (inv, origin_inv), ray.tmin, tmax, &planes, oct_inv4);
            nodes = (
                node.child_base_idx,
                (hitmask & 0xff00_0000) | node.imask as u32,
            );
            tris = (node.primitive_base_idx, hitmask & 0x00ff_ffff);
        }
        if tris.1 != 0 {
            match triangles(tris.0, tris.1, tmax) {
                Visit::Continue(t) => tmax = t,
                Visit::Stop => return,
            }
        }
        if nodes.1 & 0xff00_0000 == 0 {
            if depth == 0 {
                return;
            }
            depth -= 1;
            // SAFETY: entries below the old depth were written by the push above.
            nodes = unsafe { stack[depth].assume_init() };
        }
    }
}

/// [`traverse`] in Embree's order, for closest hits: a node's entered inner children are
/// visited nearest entry first (one entered: taken at once; more: pushed with their entry
/// distances, sorted, the nearest popped), and a stack entry whose box begins behind the
/// nearest hit found meanwhile is dropped without loading its node.
///
/// Why two orders: [`traverse`]'s fixed order by the ray's octant costs no sorting, and
/// a shadow ray, which stops at any blocker and on an unblocked path must visit every
/// node its segment crosses, gains nothing from distances. A closest-hit ray does: it
/// finds its hit sooner and drops more of the tree behind it. On an AMD Zen 5 VM
/// (2026-12-24; `bench_render --traversal`, two threads, against the octant order):
/// closest hits 0.96x to 1.05x on the living room and 1.07x to 1.09x on the street, shadow
/// rays 0.92x and 0.83x (so they keep the octant order). The render with it for closest
/// hits only, side by side with the build before, one thread each (`bench_pair.py
/// builds`, two sets of four to six rounds): living room 1.028x and 1.0075x, street
/// 1.018x and 1.035x. On the Zen 1 VM this order
/// for both kinds of ray measured 0.955x the render (the tried-list at the top).
///
/// On a tree so deep that the stack would overflow, the walk starts again in
/// [`traverse`]'s order with the nearest hit found so far, whose own stack keeps one entry
/// per level.
#[inline(always)]
fn traverse_nearest_first<const STACK: usize>(
    bvh: &Nodes,
    ray: &Ray,
    mut triangles: impl FnMut(u32, u32, f32) -> Visit,
) {
    if bvh.0.is_empty() {
        return;
    }
    let planes = Planes::new(ray.direction);
    let inv = ray.inv_direction;
    let origin_inv = -(ray.origin * inv);
    let mut tmax = ray.tmax;
    // Only entries below `depth` are ever read, and each was written first.
    let mut stack = [std::mem::MaybeUninit::<(u32, f32)>::uninit(); STACK];
    let mut depth = 0usize;
    let mut current = 0u32;
    let mut t_enter = [0f32; 8];
    loop {
        // SAFETY: the root (the BVH is not empty), or a child index: a node's inner
        // children are the `imask.count_ones()` nodes from its child base, and
        // `Nodes::new` checked that they are in range.
        let node = unsafe { bvh.0.get_unchecked(current as usize) };
        let (tris, entered) = node_entries(
            node,
            (inv, origin_inv),
            ray.tmin,
            tmax,
            &planes,
            &mut t_enter,
        );
        if tris != 0 {
            match triangles(node.primitive_base_idx, tris, tmax) {
                Visit::Continue(t) => tmax = t,
                Visit::Stop => return,
            }
        }
        let imask = node.imask as u32;
        let inner = entered & imask;
        let child = |slot: u32| node.child_base_idx + (imask & ((1u32 << slot) - 1)).count_ones();
        if inner != 0 && inner & (inner - 1) == 0 {
            current = child(inner.trailing_zeros());
            continue;
        }
        if depth + 8 > STACK {
            return restart(bvh, &Ray { tmax, ..*ray }, triangles);
        }
        push_nearest_on_top(&mut stack, &mut depth, inner, child, &t_enter);
        match pop_entered(&stack, &mut depth, tmax) {
            Some(index) => current = index,
            None => return,
        }
    }
}

/// Pushes the children `child(slot)` of the set bits of `inner` with their entry
/// distances `t_enter[slot]`, in order of decreasing distance above `depth`, so that the
/// nearest is on top. The caller leaves room for eight.
#[inline(always)]
fn push_nearest_on_top<const STACK: usize>(
    stack: &mut [std::mem::MaybeUninit<(u32, f32)>; STACK],
    depth: &mut usize,
    mut inner: u32,
    child: impl Fn(u32) -> u32,
    t_enter: &[f32; 8],
) {
    let first = *depth;
    while inner != 0 {
        let slot = inner.trailing_zeros();
        inner &= inner - 1;
        let entry = (child(slot), t_enter[slot as usize]);
        let mut k = *depth;
        while k > first {
            // SAFETY: k - 1 is in [first, depth): written in this loop.
            let below = unsafe { stack[k - 1].assume_init() };
            if below.1 >= entry.1 {
                break;
            }
            stack[k].write(below);
            k -= 1;
        }
        stack[k].write(entry);
        *depth += 1;
    }
}

/// Pops entries until one whose box begins within `tmax`, and returns its node; None when
/// the stack runs out.
#[inline(always)]
fn pop_entered<const STACK: usize>(
    stack: &[std::mem::MaybeUninit<(u32, f32)>; STACK],
    depth: &mut usize,
    tmax: f32,
) -> Option<u32> {
    while *depth > 0 {
        *depth -= 1;
        // SAFETY: only entries below the depth are read, and each was pushed first.
        let (index, t) = unsafe { stack[*depth].assume_init() };
        if t <= tmax {
            return Some(index);
        }
    }
    None
}

/// [`traverse`] out of line: the rare restart of a walk whose stack would overflow,
/// kept out of the loop's code.
#[cold]
#[inline(never)]
fn restart(bvh: &Nodes, ray: &Ray, triangles: impl FnMut(u32, u32, f32) -> Visit) {
    traverse(bvh, ray, Order::NearFirst, triangles)
}

/// For [`traverse_nearest_first`]: the node's hit leaves' triangle bits (as in
/// [`node_hits`]), the entered children by slot (bit i for slot i), and each slot's
/// entry distance in `t_enter`.
#[inline(always)]
fn node_entries(
    node: &Node,
    ray: (Vec3A, Vec3A),
    tmin: f32,
    tmax: f32,
    planes: &Planes,
    t_enter: &mut [f32; 8],
) -> (u32, u32) {
    #[cfg(all(
        target_arch = "x86_64",
        target_feature = "avx2",
        target_feature = "fma"
    ))]
    // SAFETY: the cfg guarantees the instructions exist; loads read the node's own
    // 32-byte aligned rows and 8-byte meta array, the store `t_enter`'s 8 floats.
    unsafe {
        use std::arch::x86_64::*;
        let (enter, entered) = slabs_avx2(node, ray, tmin, tmax, planes);
        _mm256_storeu_ps(t_enter.as_mut_ptr(), enter);
        // With octant 0 inner children's bits stay in 24..32, masked off here.
        let tris = child_bits_avx2(node, entered, 0) & 0x00ff_ffff;
        (tris, _mm256_movemask_ps(entered) as u32)
    }
    #[cfg(not(all(
        target_arch = "x86_64",
        target_feature = "avx2",
        target_feature = "fma"
    )))]
    {
        let (mut tris, mut entered) = (0u32, 0u32);
        for i in 0..8 {
            let (enter, leave) = child_span(node, ray, tmin, tmax, planes, i);
            t_enter[i] = enter;
            if enter <= leave {
                entered |= 1 << i;
                tris |= child_bits(node.child_meta[i] as u32, 0) & 0x00ff_ffff;
            }
        }
        (tris, entered)
    }
}

/// Which children of `node` the ray segment [tmin, tmax] enters, as obvhs' traversal
/// wants them: bits 24..32 for inner children (by traversal priority), the leaves'
/// triangles in bits 0..24. `ray` is (1 / direction, -origin / direction).
#[inline(always)]
fn node_hits(
    node: &Node,
    ray: (Vec3A, Vec3A),
    tmin: f32,
    tmax: f32,
    planes: &Planes,
    oct_inv4: u32,
) -> u32 {
    #[cfg(all(
        target_arch = "x86_64",
        target_feature = "avx2",
        target_feature = "fma"
    ))]
    {
        // SAFETY: the cfg guarantees the instructions exist; loads read the node's own
        // 32-byte aligned rows and 8-byte meta array.
        unsafe {
            let (_, entered) = slabs_avx2(node, ray, tmin, tmax, planes);
            child_bits_avx2(node, entered, oct_inv4)
        }
    }
    #[cfg(not(all(
        target_arch = "x86_64",
        target_feature = "avx2",
        target_feature = "fma"
    )))]
    {
        let mut hits = 0u32;
        for i in 0..8 {
            let (enter, leave) = child_span(node, ray, tmin, tmax, planes, i);
            if enter <= leave {
                hits |= child_bits(node.child_meta[i] as u32, oct_inv4);
            }
        }
        hits
    }
}

/// Where the ray segment [tmin, tmax] enters and leaves child `i`'s box (it enters the
/// box if the first is not past the second), one child at a time.
#[cfg(not(all(
    target_arch = "x86_64",
    target_feature = "avx2",
    target_feature = "fma"
)))]
#[inline(always)]
fn child_span(
    node: &Node,
    (inv, origin_inv): (Vec3A, Vec3A),
    tmin: f32,
    tmax: f32,
    planes: &Planes,
    i: usize,
) -> (f32, f32) {
    let [near_x, far_x, near_y, far_y, near_z, far_z] = planes.0;
    // Unfused: without the FMA feature mul_add is a library call.
    let t = |row: usize, s: f32, o: f32| node.planes[row][i] * s + o;
    let enter = t(near_x, inv.x, origin_inv.x)
        .max(t(near_y, inv.y, origin_inv.y))
        .max(t(near_z, inv.z, origin_inv.z).max(tmin));
    let leave = t(far_x, inv.x, origin_inv.x)
        .min(t(far_y, inv.y, origin_inv.y))
        .min(t(far_z, inv.z, origin_inv.z).min(tmax));
    (enter, leave)
}

/// A child's bits in `node_hits`' mask from its meta byte ([`Node`]'s `child_meta`), as
/// obvhs' CwBvhNode::get_child_and_index_bits decodes it: an inner child's slot is
/// mirrored by the ray octant, a leaf's triangle bits stand at its offset.
#[cfg(not(all(
    target_arch = "x86_64",
    target_feature = "avx2",
    target_feature = "fma"
)))]
#[inline(always)]
fn child_bits(meta: u32, oct_inv4: u32) -> u32 {
    let inner = meta & 0b11000 == 0b11000;
    let index = if inner {
        meta ^ (oct_inv4 & 0xff)
    } else {
        meta
    } & 0b11111;
    ((meta >> 5) & 0b111) << index
}

/// The eight children's entry distances, and which of them the ray segment [tmin, tmax]
/// enters (all bits of a lane set).
#[cfg(all(
    target_arch = "x86_64",
    target_feature = "avx2",
    target_feature = "fma"
))]
#[inline(always)]
unsafe fn slabs_avx2(
    node: &Node,
    (inv, origin_inv): (Vec3A, Vec3A),
    tmin: f32,
    tmax: f32,
    planes: &Planes,
) -> (std::arch::x86_64::__m256, std::arch::x86_64::__m256) {
    use std::arch::x86_64::*;
    unsafe {
        let row = |r: usize| _mm256_load_ps(node.planes[r].as_ptr());
        let slab = |near: usize, far: usize, s: f32, o: f32| {
            let (s, o) = (_mm256_set1_ps(s), _mm256_set1_ps(o));
            (
                _mm256_fmadd_ps(row(near), s, o),
                _mm256_fmadd_ps(row(far), s, o),
            )
        };
        let [near_x, far_x, near_y, far_y, near_z, far_z] = planes.0;
        let (nx, fx) = slab(near_x, far_x, inv.x, origin_inv.x);
        let (ny, fy) = slab(near_y, far_y, inv.y, origin_inv.y);
        let (nz, fz) = slab(near_z, far_z, inv.z, origin_inv.z);
        let t_enter = _mm256_max_ps(
            _mm256_max_ps(nx, ny),
            _mm256_max_ps(nz, _mm256_set1_ps(tmin)),
        );
        let t_leave = _mm256_min_ps(
            _mm256_min_ps(fx, fy),
            _mm256_min_ps(fz, _mm256_set1_ps(tmax)),
        );
        (t_enter, _mm256_cmp_ps::<_CMP_LE_OQ>(t_enter, t_leave))
    }
}

/// The entered children's bits as [`node_hits`] wants them, decoded from their meta
/// bytes (`Node::child_meta`) as the scalar `child_bits` does, eight at once.
#[cfg(all(
    target_arch = "x86_64",
    target_feature = "avx2",
    target_feature = "fma"
))]
#[inline(always)]
unsafe fn child_bits_avx2(node: &Node, entered: std::arch::x86_64::__m256, oct_inv4: u32) -> u32 {
    use std::arch::x86_64::*;
    unsafe {
        let meta =
            _mm256_cvtepu8_epi32(_mm_loadl_epi64(node.child_meta.as_ptr() as *const __m128i));
        let inner_bits = _mm256_set1_epi32(0b11000);
        let inner = _mm256_cmpeq_epi32(_mm256_and_si256(meta, inner_bits), inner_bits);
        let octant = _mm256_set1_epi32((oct_inv4 & 0xff) as i32);
        let index = _mm256_and_si256(
            _mm256_xor_si256(meta, _mm256_and_si256(inner, octant)),
            _mm256_set1_epi32(0b11111),
        );
        let bits = _mm256_and_si256(_mm256_srli_epi32::<5>(meta), _mm256_set1_epi32(0b111));
        let mask = _mm256_and_si256(_mm256_sllv_epi32(bits, index), _mm256_castps_si256(entered));
        let m = _mm_or_si128(
            _mm256_castsi256_si128(mask),
            _mm256_extracti128_si256::<1>(mask),
        );
        let m = _mm_or_si128(m, _mm_shuffle_epi32::<0b01_00_11_10>(m));
        let m = _mm_or_si128(m, _mm_shuffle_epi32::<0b10_11_00_01>(m));
        _mm_cvtsi128_si32(m) as u32
    }
}

/// Triangles by BVH slot, in blocks of eight consecutive slots; a block holds nine
/// arrays of eight floats (x, y, z of each slot's three vertices) and a tenth of the
/// slots' triangle indices (as f32 bits), so every value of a block is at a constant
/// offset and one pointer reaches them all (a stride kept in a register made the 8-wide
/// test spill).
///
/// Vertices, not edges: the watertight test is watertight because an edge two triangles
/// share is computed from the same two points in both.
///
/// The indices are what a query skips: with spatial splits one triangle fills several
/// slots, and a ray leaving it must skip all of them. Comparing eight indices with the
/// one to skip costs one load and one compare per block.
///
/// Each slot also holds two words for the caller ([`Slot::tags`]: the geometry's
/// material and light index), so that what shading reads first about a hit lies in the
/// block its test just loaded, beside the vertices its normal is computed from. Read from
/// a per-triangle array instead, they were a miss after the walk: the prefetch issued at
/// each candidate hit lands too late for the last, which is the one shaded (`perf`, the
/// living room: that load was 2.7% of the render).
///
/// A block is 12 rows of 32 bytes aligned to 64 bytes: exactly six cache lines, so a
/// test touches no line of a neighbouring block; the tags are the sixth, which tests
/// never read.
#[derive(Default)]
pub(crate) struct Triangles {
    blocks: Vec<Block>,
}

#[derive(Clone, Copy)]
#[repr(C, align(64))]
struct Block([[f32; LANES]; ROWS]);

const LANES: usize = 8;
/// The row of a block that holds triangle indices.
const IDS: usize = 9;
/// The rows of a block that hold each slot's two tags.
const TAGS: usize = 10;
const ROWS: usize = 12;

/// What a hit's slot holds beyond what its test read: the triangle's unit normal
/// (`(v1 - v0) x (v2 - v0)`, normalised) and its two tags.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Slot {
    pub normal: Vec3A,
    pub tags: [u32; 2],
}

/// The unit normal of the triangle's front side, `(v1 - v0) x (v2 - v0)` normalised: one
/// formula for a hit's normal ([`Slot::normal`]) and the geometry's
/// (`Geometry::normal`), so the two are the same bits.
#[inline]
pub(crate) fn unit_normal([v0, v1, v2]: [Vec3A; 3]) -> Vec3A {
    (v1 - v0).cross(v2 - v0).normalize()
}

/// One slot's triangle as [`Triangles::new`] takes it: its index, vertices and tags.
pub(crate) struct SlotTriangle {
    pub id: u32,
    pub vertices: [Vec3A; 3],
    pub tags: [u32; 2],
}

impl Triangles {
    /// `by_slot[i]` = the triangle in BVH slot i.
    pub(crate) fn new(by_slot: impl ExactSizeIterator<Item = SlotTriangle>) -> Triangles {
        let len = by_slot.len();
        // Unused lanes of the last block are never tested: no node names their slots.
        let mut blocks = vec![Block([[0f32; LANES]; ROWS]); len.div_ceil(LANES)];
        for (i, t) in by_slot.enumerate() {
            let rows = &mut blocks[i / LANES].0;
            for (k, v) in t.vertices.into_iter().enumerate() {
                for axis in 0..3 {
                    rows[k * 3 + axis][i % LANES] = v[axis];
                }
            }
            rows[IDS][i % LANES] = f32::from_bits(t.id);
            for (k, tag) in t.tags.into_iter().enumerate() {
                rows[TAGS + k][i % LANES] = f32::from_bits(tag);
            }
        }
        Triangles { blocks }
    }

    /// The vertices of the triangle in `slot`, its block's rows and its lane in them.
    #[inline(always)]
    fn vertices(&self, slot: u32) -> ([Vec3A; 3], &[[f32; LANES]; ROWS], usize) {
        let (block, lane) = (slot as usize / LANES, slot as usize % LANES);
        let b = &self.blocks[block].0;
        let v3 = |k: usize| Vec3A::new(b[k][lane], b[k + 1][lane], b[k + 2][lane]);
        ([v3(0), v3(3), v3(6)], b, lane)
    }

    /// The normal and tags of the triangle in `slot`.
    #[inline]
    pub(crate) fn slot(&self, slot: u32) -> Slot {
        let (vertices, b, lane) = self.vertices(slot);
        Slot {
            normal: unit_normal(vertices),
            tags: [b[TAGS][lane].to_bits(), b[TAGS + 1][lane].to_bits()],
        }
    }

    pub(crate) fn memory_bytes(&self) -> usize {
        self.blocks.len() * std::mem::size_of::<Block>()
    }

    /// The point at barycentrics (b1, b2) of the triangle in `slot`, from the vertices its
    /// test just read (in cache, where the mesh's own vertex array is a miss: 13% of the
    /// time of a living-room closest hit went to that one load), and a conservative bound
    /// on its absolute rounding error, per axis.
    ///
    /// p = v0 + (b2 e2 - b1 e1) with the edges e1 = fl(v0 - v1), e2 = fl(v2 - v0): the
    /// edges' rounding, the two products, the difference and the sum are five roundings of
    /// unit roundoff u, so |p - P| <= gamma(5) (|v0| + |b1 e1| + |b2 e2|) for the exact
    /// point P of the triangle (v0, v1, v2) at (b1, b2) (pbrt-v4's argument for its
    /// interpolated hit point; the bound uses gamma(7) as pbrt-v4 does, for margin). Any
    /// (b1, b2), however inexact, gives a point of the triangle's plane; only its
    /// evaluation needs the bound.
    #[inline]
    pub(crate) fn point(&self, slot: u32, b1: f32, b2: f32) -> (Vec3A, Vec3A) {
        let ([v0, v1, v2], _, _) = self.vertices(slot);
        let (e1, e2) = (v0 - v1, v2 - v0);
        let (d1, d2) = (e1 * b1, e2 * b2);
        let p = v0 + (d2 - d1);
        let error = (v0.abs() + d1.abs() + d2.abs()) * gamma(7);
        (p, error)
    }
}

/// pbrt's gamma(n): a bound on the relative error of n roundings, n u / (1 - n u).
#[inline]
const fn gamma(n: i32) -> f32 {
    let e = f32::EPSILON * 0.5;
    (n as f32 * e) / (1.0 - n as f32 * e)
}

/// A ray as the watertight test sees it (Woop, Benthin and Wald 2013): moved to the
/// origin, its axes permuted so that its largest direction component is z', and sheared
/// so that the direction becomes (0, 0, 1). A triangle is then hit where it covers the
/// point (0, 0) in x' and y', a 2D question answered by the signs of three edge
/// functions. Made once per ray.
#[derive(Clone, Copy)]
struct Shear {
    /// The block rows of the first vertex's x', y' and z' (the other two vertices' are 3
    /// and 6 rows on).
    rows: [usize; 3],
    /// The ray's origin in that order.
    origin: [f32; 3],
    /// x' = x - sx z, y' = y - sy z and t = sz z, for a point (x, y, z) relative to the
    /// origin in permuted axes.
    sx: f32,
    sy: f32,
    sz: f32,
}

impl Shear {
    #[inline(always)]
    fn new(ray: &Ray) -> Shear {
        // The axis of the largest component is z' (z on ties and NaN), and x' and y' follow
        // it cyclically: looked up by the three comparisons (|x| > |y|, |x| > |z|,
        // |y| > |z|, one vector compare). The axis is as random as the direction: chosen
        // by branches, and read through glam's `Vec3A` index (a match on the index), it
        // cost most of 0.7 mispredictions a ray (cachegrind's simulation, the Cornell box,
        // with `Planes::new`'s picks).
        const AXES: [[usize; 3]; 8] = {
            let mut axes = [[0; 3]; 8];
            let mut bits = 0;
            while bits < 8 {
                let (x_y, x_z, y_z) = (bits & 1 != 0, bits & 2 != 0, bits & 4 != 0);
                let kz = if x_y && x_z {
                    0
                } else if !x_y && y_z {
                    1
                } else {
                    2
                };
                axes[bits] = [(kz + 1) % 3, (kz + 2) % 3, kz];
                bits += 1;
            }
            axes
        };
        let a = ray.direction.abs();
        let [kx, ky, kz] = AXES[a.xxy().cmpgt(a.yzz()).bitmask() as usize];
        // Indexed as arrays: glam's `Vec3A` index is a match on the index, a branch each.
        let (o, d) = (ray.origin.to_array(), ray.direction.to_array());
        Shear {
            rows: [kx, ky, kz],
            origin: [o[kx], o[ky], o[kz]],
            sx: d[kx] / d[kz],
            sy: d[ky] / d[kz],
            sz: 1.0 / d[kz],
        }
    }
}

/// The nodes and triangle blocks traversal reads for obvhs' `bvh`, whose primitive `i`
/// has the vertices and tags `triangle(i)`. Each node's leaf triangles are moved to slots where a
/// run of up to eight lies in one block ([`Nodes::align_leaf_runs`]). As obvhs lays them
/// out, a run may cross a block boundary and cost a second block test (on the living
/// room 1.66 runs a ray took 1.98 block tests). Aligned, the living room traces 1% fewer
/// instructions (callgrind) and ran about 2% faster (`bench_pair.py builds`, one thread,
/// three sets of four rounds against the unaligned layout: medians 1.020, 1.059 and
/// 1.018, rounds 0.95 to 1.08) for 10% more slots (132,619 -> 145,952); the sphere
/// field's BVH and triangle data 179 -> 186 MiB, the 1e7-triangle build's 1,433 -> 1,479
/// MiB.
pub(crate) fn layout(
    bvh: &CwBvh,
    triangle: impl Fn(u32) -> ([Vec3A; 3], [u32; 2]),
) -> (Nodes, Triangles) {
    let mut nodes = Nodes::new(bvh);
    let order = nodes.align_leaf_runs();
    let tris = Triangles::new(order.into_iter().map(|old| match old {
        Some(slot) => {
            let id = bvh.primitive_indices[slot as usize];
            let (vertices, tags) = triangle(id);
            SlotTriangle { id, vertices, tags }
        }
        // Never tested: no node's run covers it.
        None => SlotTriangle {
            id: u32::MAX,
            vertices: [Vec3A::ZERO; 3],
            tags: [u32::MAX; 2],
        },
    }));
    (nodes, tris)
}

/// A ray's nearest hit among some triangles.
#[derive(Debug, Clone, Copy)]
pub(crate) struct TriangleHit {
    /// The triangle's index (`bvh.primitive_indices` of its slot, read from the block the
    /// test loaded anyway).
    pub id: u32,
    /// Its lane in the block of slots it was found in (to test that block again without
    /// it, when `keep` refuses it).
    pub lane: u32,
    /// The BVH slot it was found in (for [`Triangles::point`]).
    pub slot: u32,
    pub t: f32,
    /// Barycentric weights of the triangle's second and third vertex.
    pub b1: f32,
    pub b2: f32,
}

/// Tests the triangles in slots `base + i` for the set bits i of `mask` (i < 32), except
/// those of triangle `skip` (an index, not a slot); returns the nearest hit in
/// [ray.tmin, tmax] that `keep` accepts, or None. `stop_at_any`: return the first such
/// hit found (its t need not be the nearest). `keep` is how masked (alpha-tested)
/// surfaces are passed through: a hit it refuses is as if that triangle were not there,
/// and its block is tested again without it (rare: only masked triangles are ever
/// refused, and `|_| true` compiles the retry away).
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn test_group(
    tris: &Triangles,
    ray: &Ray,
    shear: &Shear,
    tmax: f32,
    base: u32,
    mask: u32,
    skip: u32,
    stop_at_any: bool,
    keep: &impl Fn(&TriangleHit) -> bool,
) -> Option<TriangleHit> {
    let mut best: Option<TriangleHit> = None;
    let mut limit = tmax;
    // The group's slots, re-based on the block holding `base`.
    let mut lanes = (mask as u64) << (base as usize % LANES);
    let mut block = base as usize / LANES;
    while lanes != 0 {
        let mut in_block = (lanes & 0xff) as u32;
        while in_block != 0
            && let Some(h) = test_block(tris, ray, shear, limit, block, in_block, skip)
        {
            if keep(&h) {
                limit = h.t;
                best = Some(h);
                break;
            }
            in_block &= !(1 << h.lane);
        }
        if stop_at_any && best.is_some() {
            break;
        }
        lanes >>= LANES;
        block += 1;
    }
    best
}

/// The nearest hit in [ray.tmin, tmax] among the slots of `block` whose bits are set in
/// the 8-bit `lanes`, but not of triangle `skip`.
///
/// The edge functions are products and a difference without FMA, so that an edge two
/// triangles share gives in one exactly the negative of what it gives in the other: a ray
/// is then inside one of them or on the edge of both (a zero, which counts as inside).
/// Nothing is divided until the edge functions of some lane agree in sign.
#[cfg(all(
    target_arch = "x86_64",
    target_feature = "avx2",
    target_feature = "fma"
))]
#[inline(always)]
fn test_block(
    tris: &Triangles,
    ray: &Ray,
    shear: &Shear,
    tmax: f32,
    block: usize,
    lanes: u32,
    skip: u32,
) -> Option<TriangleHit> {
    use std::arch::x86_64::*;
    let b = &tris.blocks[block].0;
    // SAFETY: the cfg guarantees AVX2 and FMA; loads read whole arrays of the block.
    unsafe {
        let ld = |k: usize| _mm256_loadu_ps(b[k].as_ptr());
        let [kx, ky, kz] = shear.rows;
        let [ox, oy, oz] = shear.origin.map(|o| _mm256_set1_ps(o));
        let (sx, sy) = (_mm256_set1_ps(shear.sx), _mm256_set1_ps(shear.sy));
        // A vertex's x' and y', and its z before scaling by sz.
        let vertex = |first: usize| {
            let z = _mm256_sub_ps(ld(first + kz), oz);
            (
                _mm256_fnmadd_ps(sx, z, _mm256_sub_ps(ld(first + kx), ox)),
                _mm256_fnmadd_ps(sy, z, _mm256_sub_ps(ld(first + ky), oy)),
                z,
            )
        };
        let (ax, ay, az) = vertex(0);
        let (bx, by, bz) = vertex(3);
        let (cx, cy, cz) = vertex(6);
        let edge = |px, py, qx, qy| _mm256_sub_ps(_mm256_mul_ps(px, qy), _mm256_mul_ps(py, qx));
        // Each the weight of the vertex opposite its edge, times det.
        let e0 = edge(bx, by, cx, cy);
        let e1 = edge(cx, cy, ax, ay);
        let e2 = edge(ax, ay, bx, by);
        let zero = _mm256_setzero_ps();
        // Zero counts as either sign. A ray in the triangle's plane has all three zero
        // (det = 0): its t is NaN and out of range.
        let inside = _mm256_or_ps(
            _mm256_cmp_ps::<_CMP_GE_OQ>(_mm256_min_ps(e0, _mm256_min_ps(e1, e2)), zero),
            _mm256_cmp_ps::<_CMP_LE_OQ>(_mm256_max_ps(e0, _mm256_max_ps(e1, e2)), zero),
        );
        let candidates = _mm256_movemask_ps(inside) as u32 & lanes;
        if candidates == 0 {
            return None;
        }
        let ids = _mm256_loadu_si256(b[IDS].as_ptr() as *const __m256i);
        let skipped = _mm256_movemask_ps(_mm256_castsi256_ps(_mm256_cmpeq_epi32(
            ids,
            _mm256_set1_epi32(skip as i32),
        ))) as u32;
        let det = _mm256_add_ps(_mm256_add_ps(e0, e1), e2);
        let z = _mm256_fmadd_ps(e0, az, _mm256_fmadd_ps(e1, bz, _mm256_mul_ps(e2, cz)));
        let t = _mm256_div_ps(_mm256_mul_ps(z, _mm256_set1_ps(shear.sz)), det);
        let in_range = _mm256_and_ps(
            _mm256_cmp_ps::<_CMP_GE_OQ>(t, _mm256_set1_ps(ray.tmin)),
            _mm256_cmp_ps::<_CMP_LE_OQ>(t, _mm256_set1_ps(tmax)),
        );
        let valid_bits = _mm256_movemask_ps(in_range) as u32 & candidates & !skipped;
        if valid_bits == 0 {
            return None;
        }
        // The nearest valid lane (on equal t the lowest slot); usually there is one.
        let lane = if valid_bits & (valid_bits - 1) == 0 {
            valid_bits.trailing_zeros()
        } else {
            let bit = _mm256_setr_epi32(1, 2, 4, 8, 16, 32, 64, 128);
            let valid = _mm256_cmpeq_epi32(
                _mm256_and_si256(_mm256_set1_epi32(valid_bits as i32), bit),
                bit,
            );
            let tv = _mm256_blendv_ps(_mm256_set1_ps(f32::INFINITY), t, _mm256_castsi256_ps(valid));
            let m = _mm256_min_ps(tv, _mm256_permute2f128_ps::<1>(tv, tv));
            let m = _mm256_min_ps(m, _mm256_permute_ps::<0b01_00_11_10>(m));
            let m = _mm256_min_ps(m, _mm256_permute_ps::<0b10_11_00_01>(m));
            let at_min = _mm256_movemask_ps(_mm256_cmp_ps::<_CMP_EQ_OQ>(tv, m)) as u32;
            (at_min & valid_bits).trailing_zeros()
        };
        let index = _mm256_set1_epi32(lane as i32);
        let pick = |x: __m256| _mm256_cvtss_f32(_mm256_permutevar8x32_ps(x, index));
        let det = pick(det);
        Some(TriangleHit {
            id: _mm256_cvtsi256_si32(_mm256_permutevar8x32_epi32(ids, index)) as u32,
            lane: lane as u32,
            slot: (block * LANES) as u32 + lane,
            t: pick(t),
            b1: pick(e1) / det,
            b2: pick(e2) / det,
        })
    }
}

/// One lane at a time, the same test as the AVX2 version (with the shear unfused).
#[cfg(not(all(
    target_arch = "x86_64",
    target_feature = "avx2",
    target_feature = "fma"
)))]
#[inline(always)]
fn test_block(
    tris: &Triangles,
    ray: &Ray,
    shear: &Shear,
    tmax: f32,
    block: usize,
    lanes: u32,
    skip: u32,
) -> Option<TriangleHit> {
    let mut best: Option<TriangleHit> = None;
    let mut bits = lanes;
    let [kx, ky, kz] = shear.rows;
    let [ox, oy, oz] = shear.origin;
    while bits != 0 {
        let lane = bits.trailing_zeros() as usize;
        bits &= bits - 1;
        let row = |k: usize| tris.blocks[block].0[k][lane];
        if row(IDS).to_bits() == skip {
            continue;
        }
        let vertex = |first: usize| {
            let z = row(first + kz) - oz;
            (
                (row(first + kx) - ox) - shear.sx * z,
                (row(first + ky) - oy) - shear.sy * z,
                z,
            )
        };
        let (ax, ay, az) = vertex(0);
        let (bx, by, bz) = vertex(3);
        let (cx, cy, cz) = vertex(6);
        let e0 = bx * cy - by * cx;
        let e1 = cx * ay - cy * ax;
        let e2 = ax * by - ay * bx;
        let det = e0 + e1 + e2;
        let inside = (e0 >= 0.0 && e1 >= 0.0 && e2 >= 0.0) || (e0 <= 0.0 && e1 <= 0.0 && e2 <= 0.0);
        // As in the AVX2 test, det = 0 (a ray in the plane) gives t = NaN, out of range.
        if !inside {
            continue;
        }
        let t = (e0 * az + e1 * bz + e2 * cz) * shear.sz / det;
        let limit = best.map_or(tmax, |b| b.t);
        if t >= ray.tmin && t <= limit && best.is_none_or(|b| t < b.t) {
            best = Some(TriangleHit {
                id: row(IDS).to_bits(),
                lane: lane as u32,
                slot: (block * LANES + lane) as u32,
                t,
                b1: e1 / det,
                b2: e2 / det,
            });
        }
    }
    best
}

/// The closest triangle the ray hits in [ray.tmin, ray.tmax] that `keep` accepts,
/// skipping triangle `skip` (its index, in every slot it fills).
#[inline]
pub(crate) fn closest_hit(
    bvh: &Nodes,
    tris: &Triangles,
    ray: &Ray,
    skip: u32,
    keep: impl Fn(&TriangleHit) -> bool,
) -> Option<TriangleHit> {
    closest_hit_with_stack::<64>(bvh, tris, ray, skip, keep)
}

/// [`closest_hit`] with a stack of `STACK` entries (tests force the restart with a small
/// one).
#[inline(always)]
fn closest_hit_with_stack<const STACK: usize>(
    bvh: &Nodes,
    tris: &Triangles,
    ray: &Ray,
    skip: u32,
    keep: impl Fn(&TriangleHit) -> bool,
) -> Option<TriangleHit> {
    let shear = Shear::new(ray);
    let mut best: Option<TriangleHit> = None;
    // Inlined on purpose: left to itself the compiler made the visitor a function of its
    // own (12% of the living room's render in `perf`), called at every hit leaf; inlined,
    // the render traces 3.4% fewer instructions (callgrind).
    traverse_nearest_first::<STACK>(
        bvh,
        ray,
        #[inline(always)]
        |base, group, tmax| match test_group(
            tris, ray, &shear, tmax, base, group, skip, false, &keep,
        ) {
            Some(h) => {
                best = Some(h);
                Visit::Continue(h.t)
            }
            None => Visit::Continue(tmax),
        },
    );
    best
}

/// Whether any triangle but triangle `skip` blocks the ray within
/// [ray.tmin, ray.tmax], among those `keep` accepts. Stops at the first blocker found.
#[inline]
pub(crate) fn occluded(
    bvh: &Nodes,
    tris: &Triangles,
    ray: &Ray,
    skip: u32,
    keep: impl Fn(&TriangleHit) -> bool,
) -> bool {
    let shear = Shear::new(ray);
    let mut blocked = false;
    // A ray to an infinite light (the sky, the sun) that is blocked is blocked by whatever
    // encloses the set, which lies at its far end; its near end is the surface it leaves,
    // with that surface's neighbours around it, where it is rarely blocked. So it walks
    // the far children first. A ray to a light at a finite distance keeps the near-first
    // order: its far end is the light, whose own triangles can't block it.
    let order = if ray.tmax == f32::INFINITY {
        Order::FarFirst
    } else {
        Order::NearFirst
    };
    traverse(bvh, ray, order, |base, group, tmax| {
        if test_group(tris, ray, &shear, tmax, base, group, skip, true, &keep).is_some() {
            blocked = true;
            Visit::Stop
        } else {
            Visit::Continue(tmax)
        }
    });
    blocked
}

/// The most rays [`closest_hits_from_origin`] walks together.
pub(crate) const PACKET: usize = 16;

/// The closest hits of up to [`PACKET`] rays, each as [`closest_hit`] finds it (`keep`
/// gets the ray's index), walked together when they all leave the local origin (0, 0, 0)
/// towards one octant: a pinhole camera's rays through one pixel, the geometry being
/// centred on the camera. Other rays are walked one by one.
///
/// Why: a pixel's camera rays are nearly one ray, yet walked one by one each loads and
/// tests the same nodes. Together, a node is tested once for all of them, with the
/// interval of their inverse directions (Wald, Benthin and Boulos 2007's interval
/// arithmetic); a hit leaf's triangles are tested for each ray, with its own nearest hit
/// so far.
///
/// Every ray finds the triangle [`closest_hit`] would, at the same bits of t, up to a
/// tie: a ray through an edge two triangles share at one distance may get the other of
/// the two, because the walk meets leaves in another order. From the origin a box's plane is met at
/// `plane * inv` exactly rounded (no origin term), which rises or falls with `inv`; the
/// interval's ends therefore bound every ray's own rounded distances, and the packet
/// enters every box any of its rays would.
#[inline]
pub(crate) fn closest_hits_from_origin(
    bvh: &Nodes,
    tris: &Triangles,
    rays: &[Ray],
    skip: u32,
    keep: impl Fn(usize, &TriangleHit) -> bool,
) -> [Option<TriangleHit>; PACKET] {
    assert!(rays.len() <= PACKET, "a packet of {} rays", rays.len());
    let mut best = [None; PACKET];
    let together = rays.len() > 1
        && cfg!(all(
            target_arch = "x86_64",
            target_feature = "avx2",
            target_feature = "fma"
        ))
        && rays.iter().all(|r| {
            r.origin == Vec3A::ZERO
                && r.direction.cmplt(Vec3A::ZERO) == rays[0].direction.cmplt(Vec3A::ZERO)
        });
    if !together {
        for (i, ray) in rays.iter().enumerate() {
            best[i] = closest_hit(bvh, tris, ray, skip, |h| keep(i, h));
        }
        return best;
    }
    #[cfg(all(
        target_arch = "x86_64",
        target_feature = "avx2",
        target_feature = "fma"
    ))]
    packet_walk::<64>(bvh, tris, rays, skip, &keep, &mut best);
    best
}

/// [`closest_hits_from_origin`]'s walk of rays that all leave the origin into one
/// octant, nearest entry first as [`traverse_nearest_first`], with the packet's interval
/// in each node test and the farthest of its rays' nearest hits as the packet's end.
#[cfg(all(
    target_arch = "x86_64",
    target_feature = "avx2",
    target_feature = "fma"
))]
#[inline(always)]
fn packet_walk<const STACK: usize>(
    bvh: &Nodes,
    tris: &Triangles,
    rays: &[Ray],
    skip: u32,
    keep: &impl Fn(usize, &TriangleHit) -> bool,
    best: &mut [Option<TriangleHit>; PACKET],
) {
    if bvh.0.is_empty() {
        return;
    }
    let planes = Planes::new(rays[0].direction);
    let (mut lo, mut hi) = (rays[0].inv_direction, rays[0].inv_direction);
    let mut tmin = rays[0].tmin;
    let mut limit = [0f32; PACKET];
    let mut shears = [Shear::new(&rays[0]); PACKET];
    for (i, r) in rays.iter().enumerate() {
        lo = lo.min(r.inv_direction);
        hi = hi.max(r.inv_direction);
        tmin = tmin.min(r.tmin);
        limit[i] = r.tmax;
        shears[i] = Shear::new(r);
    }
    let farthest =
        |limit: &[f32; PACKET]| limit[..rays.len()].iter().fold(f32::MIN, |a, &b| a.max(b));
    let mut tmax = farthest(&limit);
    let mut stack = [std::mem::MaybeUninit::<(u32, f32)>::uninit(); STACK];
    let mut depth = 0usize;
    let mut current = 0u32;
    let mut t_enter = [0f32; 8];
    loop {
        // SAFETY: as in `traverse_nearest_first`: the root, or a checked child index.
        let node = unsafe { bvh.0.get_unchecked(current as usize) };
        // SAFETY: the cfg guarantees the instructions exist.
        let (tris_bits, entered) =
            unsafe { packet_entries(node, (lo, hi), tmin, tmax, &planes, &mut t_enter) };
        if tris_bits != 0 {
            for (i, ray) in rays.iter().enumerate() {
                if let Some(h) = test_group(
                    tris,
                    ray,
                    &shears[i],
                    limit[i],
                    node.primitive_base_idx,
                    tris_bits,
                    skip,
                    false,
                    &|h| keep(i, h),
                ) {
                    limit[i] = h.t;
                    best[i] = Some(h);
                }
            }
            tmax = farthest(&limit);
        }
        let imask = node.imask as u32;
        let inner = entered & imask;
        let child = |slot: u32| node.child_base_idx + (imask & ((1u32 << slot) - 1)).count_ones();
        if inner != 0 && inner & (inner - 1) == 0 {
            current = child(inner.trailing_zeros());
            continue;
        }
        if depth + 8 > STACK {
            // Too deep a tree for the stack: each ray finishes on its own, bounded by
            // what it has found.
            for (i, ray) in rays.iter().enumerate() {
                let bounded = Ray {
                    tmax: limit[i],
                    ..*ray
                };
                if let Some(h) = closest_hit(bvh, tris, &bounded, skip, |h| keep(i, h)) {
                    best[i] = Some(h);
                }
            }
            return;
        }
        push_nearest_on_top(&mut stack, &mut depth, inner, child, &t_enter);
        match pop_entered(&stack, &mut depth, tmax) {
            Some(index) => current = index,
            None => return,
        }
    }
}

/// [`node_entries`] for a packet leaving the origin whose inverse directions lie in
/// `inv` = (lo, hi) per axis: each box's entry and exit over the whole interval, so
/// that a box is entered if any of the packet's rays enters it.
#[cfg(all(
    target_arch = "x86_64",
    target_feature = "avx2",
    target_feature = "fma"
))]
#[inline(always)]
unsafe fn packet_entries(
    node: &Node,
    (lo, hi): (Vec3A, Vec3A),
    tmin: f32,
    tmax: f32,
    planes: &Planes,
    t_enter: &mut [f32; 8],
) -> (u32, u32) {
    use std::arch::x86_64::*;
    // SAFETY: the caller's cfg guarantees the instructions; loads read the node's own
    // 32-byte aligned rows and 8-byte meta array, the store `t_enter`'s 8 floats.
    unsafe {
        let row = |r: usize| _mm256_load_ps(node.planes[r].as_ptr());
        let slab = |near: usize, far: usize, lo: f32, hi: f32| {
            let (lo, hi) = (_mm256_set1_ps(lo), _mm256_set1_ps(hi));
            let (n, f) = (row(near), row(far));
            (
                _mm256_min_ps(_mm256_mul_ps(n, lo), _mm256_mul_ps(n, hi)),
                _mm256_max_ps(_mm256_mul_ps(f, lo), _mm256_mul_ps(f, hi)),
            )
        };
        let [near_x, far_x, near_y, far_y, near_z, far_z] = planes.0;
        let (nx, fx) = slab(near_x, far_x, lo.x, hi.x);
        let (ny, fy) = slab(near_y, far_y, lo.y, hi.y);
        let (nz, fz) = slab(near_z, far_z, lo.z, hi.z);
        let enter = _mm256_max_ps(
            _mm256_max_ps(nx, ny),
            _mm256_max_ps(nz, _mm256_set1_ps(tmin)),
        );
        let leave = _mm256_min_ps(
            _mm256_min_ps(fx, fy),
            _mm256_min_ps(fz, _mm256_set1_ps(tmax)),
        );
        let entered = _mm256_cmp_ps::<_CMP_LE_OQ>(enter, leave);
        _mm256_storeu_ps(t_enter.as_mut_ptr(), enter);
        let tris = child_bits_avx2(node, entered, 0) & 0x00ff_ffff;
        (tris, _mm256_movemask_ps(entered) as u32)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::render::sampler::Rng;
    use obvhs::BvhBuildParams;
    use obvhs::rt_triangle::RtTriangle;
    use obvhs::triangle::Triangle;

    /// Against a brute-force loop over obvhs' own triangle test, on a random triangle soup
    /// large enough for several BVH levels and full leaves, built without and with
    /// spatial splits (a triangle in several slots): the same nearest t (to rounding: ours
    /// uses FMA), the same triangle unless two are that close, the skipped triangle never
    /// reported from any of its slots, and the same occlusion answer away from such ties.
    #[test]
    fn queries_agree_with_brute_force() {
        for pre_split in [false, true] {
            queries_agree_with_brute_force_for(BvhBuildParams {
                pre_split,
                ..BvhBuildParams::medium_build()
            });
        }
    }

    fn queries_agree_with_brute_force_for(params: BvhBuildParams) {
        let mut rng = Rng::for_sample(9, 8, 7, 6);
        let mut r = || rng.next_f32() * 2.0 - 1.0;
        // Some long thin triangles, the kind spatial splits cut into several slots.
        let soup: Vec<Triangle> = (0..3000)
            .map(|i| {
                let c = Vec3A::new(r(), r(), r()) * 10.0;
                let s = if i % 10 == 0 { 8.0 } else { 1.0 };
                let mut v = || c + Vec3A::new(r() * s, r(), r());
                Triangle {
                    v0: v(),
                    v1: v(),
                    v2: v(),
                }
            })
            .collect();
        let bvh = obvhs::cwbvh::builder::build_cwbvh_from_tris(
            &soup,
            params,
            &mut std::time::Duration::default(),
        );
        assert_eq!(
            params.pre_split,
            bvh.primitive_indices.len() > soup.len(),
            "splits expected exactly when asked for"
        );
        let by_slot: Vec<Triangle> = bvh
            .primitive_indices
            .iter()
            .map(|&i| soup[i as usize])
            .collect();
        let tris = Triangles::new(bvh.primitive_indices.iter().zip(&by_slot).map(|(&id, t)| {
            SlotTriangle {
                id,
                vertices: [t.v0, t.v1, t.v2],
                tags: [id, !id],
            }
        }));
        // obvhs' slot order, and the one `layout` moves leaf runs to.
        let builds = [
            (Nodes::new(&bvh), tris),
            layout(&bvh, |i| {
                let t = &soup[i as usize];
                ([t.v0, t.v1, t.v2], [i, !i])
            }),
        ];
        let reference: Vec<RtTriangle> = by_slot.iter().map(RtTriangle::from).collect();
        let (mut hits, mut blocked_checked) = (0, 0);
        for i in 0..4000 {
            let o = Vec3A::new(r(), r(), r()) * 12.0;
            let d = Vec3A::new(r(), r(), r()).normalize();
            let tmax = if i % 2 == 0 { f32::INFINITY } else { 8.0 };
            let ray = Ray::new(o, d, 0.0, tmax);
            let nearest = |skip: u32| {
                reference
                    .iter()
                    .enumerate()
                    .filter(|(s, _)| bvh.primitive_indices[*s] != skip)
                    .map(|(s, t)| (s as u32, t.intersect(&ray)))
                    .filter(|(_, t)| t.is_finite() && *t <= tmax)
                    .min_by(|a, b| a.1.total_cmp(&b.1))
            };
            // Every third ray skips the triangle it would hit first, as a ray leaving it.
            let skip = match nearest(u32::MAX) {
                Some((slot, _)) if i % 3 == 0 => bvh.primitive_indices[slot as usize],
                _ => u32::MAX,
            };
            let brute = nearest(skip);
            for (nodes, tris) in &builds {
                // A 10-entry stack overflows on most rays here, so its answers are the
                // restart's ([`restart`]).
                let small = closest_hit_with_stack::<10>(nodes, tris, &ray, skip, |_| true);
                let ours = closest_hit(nodes, tris, &ray, skip, |_| true);
                assert_eq!(
                    small.map(|h| (h.id, h.t.to_bits())),
                    ours.map(|h| (h.id, h.t.to_bits())),
                    "ray {i}: restarted walk"
                );
                if let Some(h) = ours {
                    assert_ne!(h.id, skip, "ray {i}");
                }
                match (ours, brute) {
                    (None, None) => {}
                    (Some(h), Some((slot, t))) => {
                        hits += 1;
                        assert!(
                            (h.t - t).abs() <= 1e-4 * t.max(1.0),
                            "ray {i}: t {} vs {t}",
                            h.t
                        );
                        if h.id != bvh.primitive_indices[slot as usize] {
                            let other = RtTriangle::from(&soup[h.id as usize]).intersect(&ray);
                            assert!((other - t).abs() <= 1e-4 * t.max(1.0), "ray {i}: slot");
                        }
                        let p = o + d * h.t;
                        let [a, b, c] = [0, 1, 2].map(|k| match k {
                            0 => soup[h.id as usize].v0,
                            1 => soup[h.id as usize].v1,
                            _ => soup[h.id as usize].v2,
                        });
                        let q = a * (1.0 - h.b1 - h.b2) + b * h.b1 + c * h.b2;
                        assert!((p - q).length() < 1e-3, "ray {i}: barycentrics");
                        // The slot the hit names holds that triangle's tags and normal.
                        let at = tris.slot(h.slot);
                        assert_eq!(at.tags, [h.id, !h.id], "ray {i}: tags");
                        assert_eq!(
                            at.normal.to_array(),
                            (b - a).cross(c - a).normalize().to_array(),
                            "ray {i}: normal"
                        );
                    }
                    (a, b) => {
                        // Only a grazing hit at the edge of a triangle may differ.
                        let t = a.map(|h| h.t).or(b.map(|b| b.1)).unwrap();
                        let id = a
                            .map(|h| h.id)
                            .or(b.map(|b| bvh.primitive_indices[b.0 as usize]))
                            .unwrap();
                        let tri = &soup[id as usize];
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
                    assert_eq!(
                        occluded(nodes, tris, &ray, skip, |_| true),
                        brute_blocked,
                        "ray {i}"
                    );
                }
            }
        }
        assert!(
            hits > 2000,
            "only {hits} rays hit: the test isn't testing much"
        );
        assert!(blocked_checked > 6000);
    }

    /// A medium-quality BVH over `soup` and its triangle blocks.
    fn bvh_of(soup: &[Triangle]) -> (Nodes, Triangles) {
        let bvh = obvhs::cwbvh::builder::build_cwbvh_from_tris(
            soup,
            BvhBuildParams::medium_build(),
            &mut std::time::Duration::default(),
        );
        layout(&bvh, |i| {
            let t = &soup[i as usize];
            ([t.v0, t.v1, t.v2], [i, !i])
        })
    }

    /// `Order::FarFirst` meets the far end of a ray first: rays that leave a point near a
    /// room's floor amid clutter (small triangles) reach the walls and ceiling having
    /// handed over fewer groups of clutter than near first (here 70 against 134). Both
    /// orders find the same blockers (`queries_agree_with_brute_force`, half of whose rays
    /// are infinite, checks what `occluded` answers); this checks that the order is used.
    #[test]
    fn far_first_meets_the_far_end_first() {
        let mut rng = Rng::for_sample(3, 1, 4, 1);
        let mut r = || rng.next_f32() * 2.0 - 1.0;
        // Walls of many small triangles, as a real room's are (and not all in the root's
        // leaves, where every walk would meet them first).
        let mut soup = Vec::new();
        for wall in box_faces(50.0) {
            let n = 12;
            let at = |i: u32, j: u32| {
                let (u, v) = (i as f32 / n as f32, j as f32 / n as f32);
                wall.v0 + (wall.v1 - wall.v0) * u + (wall.v2 - wall.v1) * (u * v)
            };
            for i in 0..n {
                for j in 0..n {
                    soup.push(Triangle {
                        v0: at(i, j),
                        v1: at(i + 1, j),
                        v2: at(i + 1, j + 1),
                    });
                }
            }
        }
        let walls = soup.len() as u32;
        // Rays leave a point near the floor, in clutter (furniture), upwards.
        let floor = Vec3A::new(0.0, 0.0, -45.0);
        for _ in 0..2000 {
            let c = floor + Vec3A::new(r(), r(), r()) * 5.0;
            let mut v = || c + Vec3A::new(r(), r(), r()) * 0.2;
            soup.push(Triangle {
                v0: v(),
                v1: v(),
                v2: v(),
            });
        }
        let bvh = obvhs::cwbvh::builder::build_cwbvh_from_tris(
            &soup,
            BvhBuildParams::medium_build(),
            &mut std::time::Duration::default(),
        );
        let (nodes, tris) = layout(&bvh, |i| {
            let t = &soup[i as usize];
            ([t.v0, t.v1, t.v2], [i, !i])
        });
        // How many groups of clutter a walk hands over before the first of walls.
        let clutter_before_walls = |ray: &Ray, order: Order| {
            let mut clutter = 0;
            traverse(&nodes, ray, order, |base, group, tmax| {
                let slot = base + group.trailing_zeros();
                if tris.slot(slot).tags[0] < walls {
                    return Visit::Stop;
                }
                clutter += 1;
                Visit::Continue(tmax)
            });
            clutter
        };
        let (mut far, mut near) = (0, 0);
        for _ in 0..200 {
            let d = Vec3A::new(r(), r(), r().abs() + 0.1).normalize();
            let ray = Ray::new(floor, d, 0.0, f32::INFINITY);
            far += clutter_before_walls(&ray, Order::FarFirst);
            near += clutter_before_walls(&ray, Order::NearFirst);
        }
        assert!(
            far * 3 < near * 2,
            "before the walls, far first met {far} groups of clutter, near first {near}"
        );
    }

    /// The six faces of the box [-h, h]^3 seen from inside, two triangles each.
    fn box_faces(h: f32) -> Vec<Triangle> {
        let mut soup = Vec::new();
        for axis in 0..3 {
            for side in [-h, h] {
                let corner = |a: f32, b: f32| {
                    let mut p = [0f32; 3];
                    p[axis] = side;
                    p[(axis + 1) % 3] = a;
                    p[(axis + 2) % 3] = b;
                    Vec3A::from_array(p)
                };
                let (c00, c10, c11, c01) =
                    (corner(-h, -h), corner(h, -h), corner(h, h), corner(-h, h));
                soup.push(Triangle {
                    v0: c00,
                    v1: c10,
                    v2: c11,
                });
                soup.push(Triangle {
                    v0: c00,
                    v1: c11,
                    v2: c01,
                });
            }
        }
        soup
    }

    /// The setup's lookups, against what they stand for: the shear's z' is an axis of the
    /// largest magnitude (z on a tie with it, as the branches chose), x' and y' follow it
    /// cyclically, and each axis's near plane is its min plane unless the direction is
    /// below zero (-0.0 is not, as `ray` signs its inverse).
    #[test]
    fn ray_setup_follows_the_direction() {
        let mut rng = Rng::for_sample(7, 7, 7, 7);
        let mut directions: Vec<Vec3A> = (0..2000)
            .map(|_| Vec3A::new(rng.next_f32(), rng.next_f32(), rng.next_f32()) * 2.0 - 1.0)
            .collect();
        for a in [0.0f32, -0.0, 0.5, -0.5, 1.0, -1.0] {
            for b in [0.0f32, -0.0, 0.5, -0.5, 1.0] {
                for c in [0.0f32, -0.0, 0.5, -1.0] {
                    directions.push(Vec3A::new(a, b, c));
                }
            }
        }
        for d in directions {
            let ray = ray(Vec3A::new(1.0, 2.0, 3.0), d, 0.0, f32::INFINITY);
            let Shear { rows, origin, .. } = Shear::new(&ray);
            let [kx, ky, kz] = rows;
            let a = d.abs().to_array();
            let largest = a[0].max(a[1]).max(a[2]);
            assert_eq!(a[kz], largest, "{d}: z' = {kz}");
            // Ties go to the later axis: z before y and x, y before x.
            assert!((kz + 1..3).all(|k| a[k] < largest), "{d}: z' = {kz}");
            assert_eq!([kx, ky], [(kz + 1) % 3, (kz + 2) % 3], "{d}");
            assert_eq!(origin, [kx, ky, kz].map(|k| [1.0, 2.0, 3.0][k]), "{d}");
            let Planes(planes) = Planes::new(d);
            for (axis, negative) in [d.x < 0.0, d.y < 0.0, d.z < 0.0].into_iter().enumerate() {
                let (min, max) = (2 * axis, 2 * axis + 1);
                let want = if negative { [max, min] } else { [min, max] };
                assert_eq!(planes[2 * axis..2 * axis + 2], want, "{d}: axis {axis}");
            }
        }
    }

    /// A ray along an axis whose other components are zeros of either sign meets the box
    /// around it. With a -0.0 component it used to enter no node (its inverse was
    /// negative, its planes read as for a positive direction) and escape: the sky seen
    /// through the ceiling of a sealed room.
    #[test]
    fn axis_rays_with_signed_zeros_hit_what_is_ahead() {
        let (bvh, tris) = bvh_of(&box_faces(5.0));
        let mut checked = 0;
        for axis in 0..3 {
            for forward in [-1.0f32, 1.0] {
                for zeros in 0..4 {
                    let mut d = [0f32; 3];
                    d[axis] = forward;
                    d[(axis + 1) % 3] = if zeros & 1 == 0 { 0.0 } else { -0.0 };
                    d[(axis + 2) % 3] = if zeros & 2 == 0 { 0.0 } else { -0.0 };
                    let d = Vec3A::from_array(d);
                    for o in [Vec3A::ZERO, Vec3A::new(1.5, -2.5, 0.75)] {
                        let ray = ray(o, d, 0.0, f32::INFINITY);
                        let h = closest_hit(&bvh, &tris, &ray, u32::MAX, |_| true);
                        let want = 5.0 - forward * o[axis];
                        assert!(
                            h.is_some_and(|h| (h.t - want).abs() < 1e-4),
                            "ray from {o} along {d:?}: {h:?}, expected t {want}"
                        );
                        assert!(occluded(&bvh, &tris, &ray, u32::MAX, |_| true), "{d:?}");
                        checked += 1;
                    }
                }
            }
        }
        assert_eq!(checked, 48);
    }

    /// Rays from inside a turned box aimed at points on its edges (the two triangles of a
    /// face share a diagonal, two faces share each of the twelve box edges) all hit it:
    /// the test is watertight. Moller-Trumbore let 7% of these rays through.
    #[test]
    fn rays_at_shared_edges_do_not_pass_between_triangles() {
        let mut rng = Rng::for_sample(2, 7, 1, 8);
        let mut r = || rng.next_f32();
        for (axis, degrees) in [
            (Vec3A::Y, 45f32),
            (Vec3A::new(1.0, 2.0, 3.0), 37.0),
            (Vec3A::new(3.0, -1.0, 2.0), 61.0),
        ] {
            let turn = glam::Quat::from_axis_angle(axis.normalize().into(), degrees.to_radians());
            let mut soup = box_faces(2.5);
            for t in &mut soup {
                for v in [&mut t.v0, &mut t.v1, &mut t.v2] {
                    *v = Vec3A::from(turn * glam::Vec3::from(*v));
                }
            }
            let (bvh, tris) = bvh_of(&soup);
            let mut escaped = 0;
            for i in 0..20_000 {
                let t = &soup[i % soup.len()];
                let (p, q) = match i / soup.len() % 3 {
                    0 => (t.v0, t.v1),
                    1 => (t.v1, t.v2),
                    _ => (t.v2, t.v0),
                };
                let at = p + (q - p) * r();
                let o = Vec3A::from(turn * glam::Vec3::new(r() - 0.5, r() - 0.5, r() - 0.5));
                let ray = ray(o, at - o, 0.0, f32::INFINITY);
                let hit = closest_hit(&bvh, &tris, &ray, u32::MAX, |_| true);
                if hit.is_none() || !occluded(&bvh, &tris, &ray, u32::MAX, |_| true) {
                    escaped += 1;
                }
            }
            assert_eq!(escaped, 0, "{degrees} degrees about {axis}: rays escaped");
        }
    }

    /// `Triangles::point` against the exact point of the triangle's own vertices (in
    /// f64), at every scale and for barycentrics inside and outside the triangle: within
    /// its error bound on every axis, and the bound not wasteful (under 64 ulps of the
    /// largest coordinate).
    #[test]
    fn hit_point_is_within_its_error_bound() {
        let mut rng = Rng::for_sample(3, 1, 4, 1);
        let mut r = || rng.next_f32() * 2.0 - 1.0;
        for scale in [1e-3f32, 1.0, 1e3, 1e6] {
            let tris: Vec<[Vec3A; 3]> = (0..2000)
                .map(|_| {
                    let c = Vec3A::new(r(), r(), r()) * scale * 10.0;
                    [0, 1, 2].map(|_| c + Vec3A::new(r(), r(), r()) * scale)
                })
                .collect();
            let blocks = Triangles::new(tris.iter().enumerate().map(|(i, t)| SlotTriangle {
                id: i as u32,
                vertices: *t,
                tags: [0; 2],
            }));
            for (slot, t) in tris.iter().enumerate() {
                let (b1, b2) = (r() * 0.75 + 0.25, r() * 0.75 + 0.25);
                let (p, error) = blocks.point(slot as u32, b1, b2);
                let [a, b, c] = t.map(|v| v.as_dvec3());
                let (b1d, b2d) = (b1 as f64, b2 as f64);
                let exact = a * (1.0 - b1d - b2d) + b * b1d + c * b2d;
                let off = (p.as_dvec3() - exact).abs();
                let ulp =
                    t.iter().map(|v| v.abs().max_element()).fold(0.0, f32::max) * f32::EPSILON;
                for axis in 0..3 {
                    assert!(
                        off[axis] <= error[axis] as f64,
                        "scale {scale}: off by {} > bound {}",
                        off[axis],
                        error[axis]
                    );
                    assert!(error[axis] < 64.0 * ulp, "bound {} wasteful", error[axis]);
                }
            }
        }
    }

    /// A packet of rays from the origin finds, for each ray, the triangle that ray finds
    /// alone (or, at a tie on a shared edge, another at the same bits of t), with each
    /// ray's own `keep`: on a triangle soup around the origin and the box around it, for
    /// bundles as narrow as a pixel's and as wide as a fifth of a radian, tmin and tmax
    /// varied by ray, and with a stack small enough to force the walk's restart.
    #[test]
    fn packets_find_what_single_rays_find() {
        let mut rng = Rng::for_sample(4, 4, 4, 4);
        let mut r = || rng.next_f32() * 2.0 - 1.0;
        let mut soup: Vec<Triangle> = (0..2000)
            .map(|_| {
                let c = Vec3A::new(r(), r(), r()) * 12.0;
                let mut v = || c + Vec3A::new(r(), r(), r()) * 1.5;
                Triangle {
                    v0: v(),
                    v1: v(),
                    v2: v(),
                }
            })
            .collect();
        soup.extend(box_faces(20.0));
        let (bvh, tris) = bvh_of(&soup);
        // Ray i refuses one triangle in three, a different third for each ray.
        let keep = |i: usize, h: &TriangleHit| !(h.id as usize + i).is_multiple_of(3);
        // Hits are counted in the first walk only: builds without AVX2 have no second.
        let (mut together, mut ties, mut hits, mut compared) = (0, 0, 0, 0);
        for bundle in 0..600 {
            let centre = Vec3A::new(r(), r(), r()).normalize();
            let spread = [1e-3, 3e-2, 0.2][bundle % 3];
            let n = 1 + bundle % PACKET;
            let rays: Vec<Ray> = (0..n)
                .map(|k| {
                    let d = (centre + Vec3A::new(r(), r(), r()) * spread).normalize();
                    let tmin = if k % 4 == 1 { 0.5 } else { 0.0 };
                    let tmax = if k % 5 == 2 {
                        4.0 + 10.0 * r().abs()
                    } else {
                        f32::INFINITY
                    };
                    ray(Vec3A::ZERO, d, tmin, tmax)
                })
                .collect();
            let same_octant = rays
                .iter()
                .all(|x| x.direction.cmplt(Vec3A::ZERO) == rays[0].direction.cmplt(Vec3A::ZERO));
            #[allow(unused_mut)] // pushed to only where the AVX2 walk is built
            let mut walks = vec![closest_hits_from_origin(&bvh, &tris, &rays, u32::MAX, keep)];
            if same_octant && n > 1 {
                together += 1;
                #[cfg(all(
                    target_arch = "x86_64",
                    target_feature = "avx2",
                    target_feature = "fma"
                ))]
                {
                    let mut restarted = [None; PACKET];
                    packet_walk::<9>(&bvh, &tris, &rays, u32::MAX, &keep, &mut restarted);
                    walks.push(restarted);
                }
            }
            for (w, found) in walks.iter().enumerate() {
                for (i, ray) in rays.iter().enumerate() {
                    let alone = closest_hit(&bvh, &tris, ray, u32::MAX, |h| keep(i, h));
                    match (found[i], alone) {
                        (Some(p), Some(a)) => {
                            assert_eq!(p.t.to_bits(), a.t.to_bits(), "bundle {bundle} ray {i}");
                            assert!(keep(i, &p));
                            ties += (p.id != a.id) as u32;
                            compared += 1;
                            hits += (w == 0) as u32;
                        }
                        (None, None) => {}
                        (p, a) => panic!("bundle {bundle} ray {i}: packet {p:?}, alone {a:?}"),
                    }
                }
                assert!(found[rays.len()..].iter().all(Option::is_none));
            }
        }
        assert!(together > 300, "only {together} bundles walked together");
        assert!(hits > 3000, "only {hits} hits");
        assert!(
            ties < compared / 100,
            "{ties} ties in {compared} hits compared"
        );
    }

    /// A `keep` that refuses some triangles (a mask) gives what brute force gives over
    /// the triangles it accepts, for closest hits and occlusion: on a stack of cards (as
    /// leaves are), where a ray crosses many refused triangles before one it keeps.
    #[test]
    fn refused_triangles_are_passed_through() {
        let mut rng = Rng::for_sample(5, 4, 3, 2);
        let mut r = || rng.next_f32();
        let mut cards = Vec::new();
        for layer in 0..40 {
            for _ in 0..40 {
                let (x, y, z) = (r() * 8.0, r() * 8.0, layer as f32 * 0.25);
                let corner = |dx: f32, dy: f32| Vec3A::new(x + dx, y + dy, z);
                cards.push(Triangle {
                    v0: corner(0.0, 0.0),
                    v1: corner(1.5, 0.0),
                    v2: corner(0.0, 1.5),
                });
            }
        }
        let (bvh, tris) = bvh_of(&cards);
        let reference: Vec<RtTriangle> = cards.iter().map(RtTriangle::from).collect();
        // Two triangles in three are refused.
        let keep = |h: &TriangleHit| h.id.is_multiple_of(3);
        let mut refused_first = 0;
        for _ in 0..3000 {
            let o = Vec3A::new(r() * 8.0, r() * 8.0, -1.0);
            let d = Vec3A::new(r() - 0.5, r() - 0.5, 1.0).normalize();
            let ray = Ray::new(o, d, 0.0, f32::INFINITY);
            let nearest_kept = (0..reference.len())
                .filter(|s| s % 3 == 0)
                .map(|s| (s as u32, reference[s].intersect(&ray)))
                .filter(|(_, t)| t.is_finite())
                .min_by(|a, b| a.1.total_cmp(&b.1));
            let ours = closest_hit(&bvh, &tris, &ray, u32::MAX, keep);
            if closest_hit(&bvh, &tris, &ray, u32::MAX, |_| true).is_some_and(|h| !keep(&h)) {
                refused_first += 1;
            }
            // Cards of one layer overlap: equal t, so compare t (and that it was kept).
            assert_eq!(ours.is_some(), nearest_kept.is_some());
            if let (Some(h), Some((_, t))) = (ours, nearest_kept) {
                assert!(keep(&h));
                assert!((h.t - t).abs() <= 1e-4 * t.max(1.0), "t {} vs {t}", h.t);
            }
            assert_eq!(occluded(&bvh, &tris, &ray, u32::MAX, keep), ours.is_some());
        }
        assert!(
            refused_first > 1000,
            "only {refused_first} rays met a refused card first"
        );
    }
}
