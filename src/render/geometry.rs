//! World geometry for ray queries: the scene's triangles re-centred on a render origin,
//! converted to f32, in an obvhs CWBVH; plus robust spawning of secondary rays.
//!
//! Re-centring is what keeps a set placed 1e5 units from the world origin as precise as
//! one at the origin: f32 carries ~7 digits, so coordinates are made small (relative to
//! the camera) in f64 before they are rounded. Ray origins are then offset off surfaces by
//! a bound on the rounding error of the hit point (pbrt-v4's OffsetRayOrigin), which grows
//! with the magnitude of the coordinates, so the offset is right at any scale.

use super::traversal::{self, PACKET, TriangleHit};
use crate::scene::Scene;
use glam::{DVec3, Vec3A};
use obvhs::BvhBuildParams;
use obvhs::cwbvh::CwBvh;
use obvhs::triangle::Triangle;
use std::time::{Duration, Instant};

pub(crate) const NO_INDEX: u32 = u32::MAX;

/// Per-triangle shading data, indexed by triangle (the scene's order, degenerate ones left
/// out). The triangle's unit normal is not here: [`Geometry::normal`] computes it from
/// the vertices, and a hit brings it ([`Hit::normal`]).
#[derive(Debug, Clone, Copy)]
pub struct PrimInfo {
    /// Index into the scene's materials, or [`NO_INDEX`] (reflects nothing).
    pub material: u32,
    /// Index into the area-light list, or [`NO_INDEX`].
    pub light: u32,
    /// Index of the mesh it came from, and of the triangle in that mesh.
    pub mesh: u32,
    pub triangle: u32,
}

pub struct Geometry {
    /// World position that maps to (0, 0, 0) in the f32 coordinates below.
    pub origin: DVec3,
    /// Local units per world unit: a power of two (so applying it rounds nothing) that
    /// brings the set's extent around the origin to about 2^20. obvhs' CWBVH traversal
    /// skips boxes closer than an absolute 1e-4 along the ray; at this size that is a
    /// relative 1e-10 whatever the set's own units (a 2 mm set would otherwise lose its
    /// corners). Distances along local rays are world distances times `scale`.
    pub scale: f64,
    bvh: super::traversal::Nodes,
    /// Triangles by BVH slot (obvhs' `primitive_indices` applied), so traversal reads them
    /// sequentially.
    tris: super::traversal::Triangles,
    verts: Vec<[Vec3A; 3]>,
    pub info: Vec<PrimInfo>,
    pub build_seconds: f64,
    /// Triangles dropped because they became degenerate in f32 after re-centring.
    pub degenerate_in_f32: usize,
    /// Triangles dropped as exact duplicates of others (`render::duplicates`).
    pub duplicates: usize,
}

/// A closest hit, with what shading and spawning need.
#[derive(Debug, Clone, Copy)]
pub struct Hit {
    pub t: f32,
    /// Index into [`Geometry::info`].
    pub prim: u32,
    /// What `intersect_from` / `occluded_from` take to skip this triangle: its index (the
    /// same as `prim`; with spatial splits a triangle fills several BVH slots, and a ray
    /// leaving it skips them all).
    pub slot: u32,
    /// Hit point from its barycentrics on the triangle (more precise than o + t d), from
    /// the vertex and edges its test read (`Triangles::point`).
    pub p: Vec3A,
    /// Conservative bound on the absolute rounding error of `p`, per axis.
    pub p_error: Vec3A,
    /// Barycentric weights of the second and third vertex.
    pub b1: f32,
    pub b2: f32,
    /// The triangle's unit geometric normal ([`Geometry::normal`]), material and light
    /// ([`PrimInfo::material`], [`PrimInfo::light`]), from the triangle data the hit's test
    /// loaded rather than from `info`, a miss (`traversal::Slot`).
    pub normal: Vec3A,
    pub material: u32,
    pub light: u32,
}

#[cfg_attr(target_arch = "x86_64", allow(dead_code))]
#[inline]
fn next_float_up(v: f32) -> f32 {
    if v.is_infinite() && v > 0.0 {
        return v;
    }
    let v = if v == -0.0 { 0.0 } else { v };
    let bits = v.to_bits();
    f32::from_bits(if v >= 0.0 { bits + 1 } else { bits - 1 })
}

#[cfg_attr(target_arch = "x86_64", allow(dead_code))]
#[inline]
fn next_float_down(v: f32) -> f32 {
    if v.is_infinite() && v < 0.0 {
        return v;
    }
    let v = if v == 0.0 { -0.0 } else { v };
    let bits = v.to_bits();
    f32::from_bits(if v > 0.0 { bits - 1 } else { bits + 1 })
}

/// Moves `p` off its surface along the normal, to the side `w` points to, by at least its
/// error bound, so a ray leaving from there can't hit the surface it starts on.
#[inline]
pub(crate) fn offset_ray_origin(p: Vec3A, p_error: Vec3A, n: Vec3A, w: Vec3A) -> Vec3A {
    let d = n.abs().dot(p_error);
    let mut offset = n * d;
    if w.dot(n) < 0.0 {
        offset = -offset;
    }
    round_away(p + offset, offset)
}

/// Each coordinate of `po` moved one float further in the direction of the same
/// coordinate of `offset` (none where it is 0): pbrt-v4's NextFloatUp/Down after
/// OffsetRayOrigin, so rounding in `p + offset` can't undo the offset.
#[cfg(target_arch = "x86_64")]
#[inline]
fn round_away(po: Vec3A, offset: Vec3A) -> Vec3A {
    use std::arch::x86_64::*;
    // Branchless: the offset's sign is random from bounce to bounce, and branching on it
    // per axis was the renderer's most mispredicted code.
    // SAFETY: SSE2 is part of x86_64.
    unsafe {
        let bits = _mm_castps_si128(po.into());
        let off: __m128 = offset.into();
        let zero = _mm_setzero_ps();
        let up = _mm_castps_si128(_mm_cmpgt_ps(off, zero));
        let down = _mm_castps_si128(_mm_cmplt_ps(off, zero));
        // Away from zero (+1 on the bits) when the value's sign matches the direction,
        // towards it (-1) otherwise; from +-0 to the smallest subnormal of the direction.
        let negative = _mm_cmplt_epi32(bits, _mm_setzero_si128());
        let step = _mm_or_si128(_mm_xor_si128(negative, down), _mm_set1_epi32(1));
        let moved = _mm_add_epi32(bits, step);
        let is_zero = _mm_cmpeq_epi32(
            _mm_and_si128(bits, _mm_set1_epi32(i32::MAX)),
            _mm_setzero_si128(),
        );
        let from_zero = _mm_or_si128(
            _mm_and_si128(down, _mm_set1_epi32(i32::MIN)),
            _mm_set1_epi32(1),
        );
        let moved = _mm_or_si128(
            _mm_and_si128(is_zero, from_zero),
            _mm_andnot_si128(is_zero, moved),
        );
        let any = _mm_or_si128(up, down);
        let out = _mm_or_si128(_mm_and_si128(any, moved), _mm_andnot_si128(any, bits));
        Vec3A::from(_mm_castsi128_ps(out))
    }
}

#[cfg(not(target_arch = "x86_64"))]
#[inline]
fn round_away(mut po: Vec3A, offset: Vec3A) -> Vec3A {
    for i in 0..3 {
        if offset[i] > 0.0 {
            po[i] = next_float_up(po[i]);
        } else if offset[i] < 0.0 {
            po[i] = next_float_down(po[i]);
        }
    }
    po
}

/// Drops exact duplicates (`render::duplicates`) from `tris` and `info` (kept in step);
/// returns how many. Material and emission (the mesh's) are part of what is compared.
fn drop_duplicates(
    meshes: &[crate::scene::Mesh],
    tris: &mut Vec<Triangle>,
    info: &mut Vec<PrimInfo>,
) -> usize {
    let verts: Vec<[Vec3A; 3]> = tris.iter().map(|t| [t.v0, t.v1, t.v2]).collect();
    let looks: Vec<u64> = info
        .iter()
        .map(|p| {
            let e = meshes[p.mesh as usize].emission.map_or(0, |e| {
                e.to_array()
                    .iter()
                    .fold(0u64, |h, c| h.rotate_left(21) ^ c.to_bits() as u64)
            });
            ((p.material as u64) << 32) ^ e
        })
        .collect();
    let keep = super::duplicates::first_of_each(&verts, &looks);
    let before = tris.len();
    let mut k = keep.iter();
    tris.retain(|_| *k.next().unwrap());
    let mut k = keep.iter();
    info.retain(|_| *k.next().unwrap());
    before - tris.len()
}

/// BVH build quality by size: below a million triangles the slowest preset (full
/// reinsertion) costs at most about a second more and traces faster (the living room,
/// 131,807 triangles: 0.10 s to build either way, 4% more samples/s than `medium`; a
/// 0.8M-triangle city: 1.5 s against 0.7 s). Above, its build time grows faster than it
/// repays (1.0M triangles: 2.2 s against 0.8 s), and the 1e7-triangle build would double.
///
/// Spatial splits (obvhs' `pre_split`: a large or long thin triangle's box cut into
/// several tighter ones, each a BVH slot of the same triangle) are on: traversal skips the
/// triangle a ray leaves by its index, stored beside the vertices in every slot it fills
/// (`traversal::Triangles`), so splits cost the self-intersection rule nothing. On the
/// living room (131,807 triangles, architectural: walls, long mouldings) they took
/// render instructions from 2.196e9 to 2.164e9 (callgrind, 1+2 spp); the preset itself
/// mattered less (very_slow_build: 2.193e9 without splits, 2.167e9 with). The preset
/// splits few (131,807 triangles -> 132,619 boxes); splitting more (obvhs'
/// `split_aabbs_precise` from 1x the mean box area, factors 1.4 and 1.3: 144,203 boxes)
/// traced 2% slower, and PLOC's wider searches (`High`, `VeryHigh`) were within 1% of
/// `Medium` in instructions (2026-12-22).
///
/// Tried on 2026-12-24 and not kept: a binned SAH BVH2 with spatial splits inside the
/// build (Stich et al. 2009's SBVH: 32 bins, splits tried where the object split's
/// children overlap, reference unsplitting; what Embree builds at high quality), fed to
/// the same CWBVH conversion. On the living room's 2^20 random segments
/// (`bench_render --traversal`, node visits counted) it gave 7.5 node visits a
/// closest-hit ray without splits and 7.6 to 7.7 with them (151,578 to 178,295
/// references), against this preset's 6.5; a shadow ray 4.4 to 4.8 against 3.8. With
/// obvhs' reinsertion after it, 6.7 and 3.8 at best. Splitting more with obvhs' own
/// pre-splits was no faster either (README, Performance). Nor does obvhs' CWBVH
/// conversion's leaf cost (`PRIM_COST`, 0.3 against a node's 1; our leaves' triangles are
/// tested eight at once, so a per-triangle cost overstates them) matter: set from 0.1 to
/// 1.0 in a patched obvhs, closest hits on the living room's segments visited 5.57 to
/// 5.62 nodes and 1.25 to 1.27 triangle blocks, the street's not a hundredth different.
/// The format's leaves of at most three triangles bound what it can change.
fn build_params(triangles: usize) -> BvhBuildParams {
    let preset = if triangles < 1_000_000 {
        BvhBuildParams::very_slow_build()
    } else {
        BvhBuildParams::medium_build()
    };
    BvhBuildParams {
        pre_split: true,
        ..preset
    }
}

impl Geometry {
    /// The local scale (see [`Geometry::scale`]) for all geometry of `scene`, its Facade
    /// included, seen from `origin`.
    pub(crate) fn scale_for(scene: &Scene, origin: DVec3) -> f64 {
        let mut extent = scene
            .meshes
            .iter()
            .flat_map(|m| m.positions.iter())
            .map(|p| (*p - origin).abs().max_element())
            .fold(0.0f64, f64::max);
        if let Some(f) = &scene.facade {
            for m in &f.asset.meshes {
                for p in &m.positions {
                    extent = extent.max((f.asset.at + p.as_dvec3() - origin).abs().max_element());
                }
            }
        }
        if extent > 0.0 && extent.is_finite() {
            (2f64).powi(20 - extent.log2().ceil() as i32)
        } else {
            1.0
        }
    }

    /// Builds the BVH over every mesh of `scene`, re-centred on `origin`. Emissive
    /// triangles are numbered in order: the k-th one has `light == k`.
    pub(crate) fn build(scene: &Scene, origin: DVec3) -> Geometry {
        Self::build_meshes(&scene.meshes, origin, Self::scale_for(scene, origin))
    }

    /// The BVH of a Facade's six meshes (mesh index = face index), for the same frame.
    pub(crate) fn build_facade(
        asset: &crate::asset::FacadeAsset,
        origin: DVec3,
        scale: f64,
    ) -> Geometry {
        let meshes: Vec<crate::scene::Mesh> = asset
            .meshes
            .iter()
            .map(|m| crate::scene::Mesh {
                name: format!("facade-{}", m.face.name()),
                positions: m
                    .positions
                    .iter()
                    .map(|p| asset.at + p.as_dvec3())
                    .collect(),
                triangles: m.triangles.clone(),
                normals: Vec::new(),
                uvs: Vec::new(),
                material: None,
                emission: None,
            })
            .collect();
        Self::build_meshes(&meshes, origin, scale)
    }

    pub(crate) fn build_meshes(
        meshes: &[crate::scene::Mesh],
        origin: DVec3,
        scale: f64,
    ) -> Geometry {
        let start = Instant::now();
        let triangle_count: usize = meshes.iter().map(|m| m.triangles.len()).sum();
        let mut tris = Vec::with_capacity(triangle_count);
        let mut info = Vec::with_capacity(triangle_count);
        let mut degenerate = 0;
        for (mi, mesh) in meshes.iter().enumerate() {
            let local: Vec<Vec3A> = mesh
                .positions
                .iter()
                .map(|p| Vec3A::from(((*p - origin) * scale).as_vec3()))
                .collect();
            for (ti, t) in mesh.triangles.iter().enumerate() {
                let [a, b, c] = t.map(|i| local[i as usize]);
                let n = (b - a).cross(c - a);
                if !n.is_finite() || n.length_squared() == 0.0 {
                    degenerate += 1;
                    continue;
                }
                tris.push(Triangle {
                    v0: a,
                    v1: b,
                    v2: c,
                });
                info.push(PrimInfo {
                    material: mesh.material.unwrap_or(NO_INDEX),
                    light: NO_INDEX,
                    mesh: mi as u32,
                    triangle: ti as u32,
                });
            }
        }
        let duplicates = drop_duplicates(meshes, &mut tris, &mut info);
        let mut core = Duration::default();
        let bvh = if tris.is_empty() {
            CwBvh::default()
        } else {
            obvhs::cwbvh::builder::build_cwbvh_from_tris(&tris, build_params(tris.len()), &mut core)
        };
        // Traversal reads triangles by BVH slot; with spatial splits a triangle fills
        // several slots, so everything else stays indexed by triangle.
        let mut light_index = 0u32;
        for p in info.iter_mut() {
            if meshes[p.mesh as usize].emission.is_some() {
                p.light = light_index;
                light_index += 1;
            }
        }
        let (bvh, rt) = super::traversal::layout(&bvh, |i| {
            let (t, p) = (&tris[i as usize], &info[i as usize]);
            ([t.v0, t.v1, t.v2], [p.material, p.light])
        });
        let verts = tris.iter().map(|t| [t.v0, t.v1, t.v2]).collect();
        Geometry {
            origin,
            scale,
            bvh,
            tris: rt,
            verts,
            info,
            build_seconds: start.elapsed().as_secs_f64(),
            degenerate_in_f32: degenerate,
            duplicates,
        }
    }

    pub fn triangle_count(&self) -> usize {
        self.info.len()
    }

    /// Bytes held by the acceleration structure and per-triangle data.
    pub fn memory_bytes(&self) -> usize {
        use std::mem::size_of;
        self.bvh.memory_bytes()
            + self.tris.memory_bytes()
            + self.verts.len() * size_of::<[Vec3A; 3]>()
            + self.info.len() * size_of::<PrimInfo>()
    }

    /// The vertices of triangle `prim`, in local (re-centred, scaled) coordinates.
    #[inline]
    pub fn vertices(&self, prim: u32) -> [Vec3A; 3] {
        self.verts[prim as usize]
    }

    /// The unit geometric normal of triangle `prim`'s front side
    /// (`traversal::unit_normal`): the same bits as [`Hit::normal`] of a hit on it.
    pub fn normal(&self, prim: u32) -> Vec3A {
        super::traversal::unit_normal(self.verts[prim as usize])
    }

    /// Closest hit along the ray within [tmin, tmax].
    #[inline]
    pub fn intersect(&self, origin: Vec3A, dir: Vec3A, tmin: f32, tmax: f32) -> Option<Hit> {
        self.intersect_from(origin, dir, tmin, tmax, NO_INDEX)
    }

    /// As [`Geometry::intersect`] for a ray leaving triangle `from`
    /// ([`Hit::slot`]; NO_INDEX for none), which it can't hit:
    /// the offset origin keeps it off the surface, but the triangle test has no
    /// error bound on t, so at grazing angles it could report the triangle itself.
    #[inline]
    pub fn intersect_from(
        &self,
        origin: Vec3A,
        dir: Vec3A,
        tmin: f32,
        tmax: f32,
        from: u32,
    ) -> Option<Hit> {
        self.intersect_where(origin, dir, tmin, tmax, from, |_, _, _| true)
    }

    /// As [`Geometry::intersect_from`], among the hits `keep(prim, b1, b2)` accepts: the
    /// others are passed through (masked surfaces).
    #[inline]
    pub(crate) fn intersect_where(
        &self,
        origin: Vec3A,
        dir: Vec3A,
        tmin: f32,
        tmax: f32,
        from: u32,
        keep: impl Fn(u32, f32, f32) -> bool,
    ) -> Option<Hit> {
        let ray = super::traversal::ray(origin, dir, tmin, tmax);
        let h = super::traversal::closest_hit(&self.bvh, &self.tris, &ray, from, |h| {
            keep(h.id, h.b1, h.b2)
        })?;
        Some(self.hit(h))
    }

    /// The closest hits of rays from the local origin (0, 0, 0), each (direction, tmin,
    /// tmax), among the hits `keep(ray, prim, b1, b2)` accepts: what
    /// [`Geometry::intersect_where`] finds for each (as [`Geometry::hit`] makes it a
    /// [`Hit`]), up to which of two triangles a ray through their shared edge gets
    /// (`traversal::closest_hits_from_origin`), walked together.
    #[inline]
    pub(crate) fn intersect_from_origin(
        &self,
        rays: &[(Vec3A, f32, f32)],
        keep: impl Fn(usize, u32, f32, f32) -> bool,
    ) -> [Option<TriangleHit>; PACKET] {
        let mut packet = [traversal::ray(Vec3A::ZERO, Vec3A::Z, 0.0, 0.0); PACKET];
        for (r, &(dir, tmin, tmax)) in packet.iter_mut().zip(rays) {
            *r = traversal::ray(Vec3A::ZERO, dir, tmin, tmax);
        }
        traversal::closest_hits_from_origin(
            &self.bvh,
            &self.tris,
            &packet[..rays.len()],
            NO_INDEX,
            |i, h| keep(i, h.id, h.b1, h.b2),
        )
    }

    /// A hit as shading wants it, from what the triangle test found.
    #[inline(always)]
    pub(crate) fn hit(&self, h: TriangleHit) -> Hit {
        let (t, prim, b1, b2) = (h.t, h.id, h.b1, h.b2);
        let (p, p_error) = self.tris.point(h.slot, b1, b2);
        let slot = self.tris.slot(h.slot);
        let [material, light] = slot.tags;
        Hit {
            t,
            prim,
            slot: prim,
            p,
            p_error,
            b1,
            b2,
            normal: slot.normal,
            material,
            light,
        }
    }

    /// Whether anything but triangle `from` ([`Hit::slot`]) blocks the segment from `origin` along `dir`
    /// up to `tmax`. Stops at the first blocker (the semantics of obvhs' `ray_traverse_miss`),
    /// not a closest-hit search.
    #[inline]
    pub fn occluded_from(&self, origin: Vec3A, dir: Vec3A, tmax: f32, from: u32) -> bool {
        self.occluded_where(origin, dir, tmax, from, |_, _, _| true)
    }

    /// As [`Geometry::occluded_from`], with only the hits `keep(prim, b1, b2)` accepts
    /// blocking. Not inlined: inlined into the path loop, it left that loop's code
    /// slower (living room, 0.875 against 0.882 M samples/s).
    #[inline(never)]
    pub(crate) fn occluded_where(
        &self,
        origin: Vec3A,
        dir: Vec3A,
        tmax: f32,
        from: u32,
        keep: impl Fn(u32, f32, f32) -> bool,
    ) -> bool {
        let ray = super::traversal::ray(origin, dir, 0.0, tmax);
        super::traversal::occluded(&self.bvh, &self.tris, &ray, from, |h| {
            keep(h.id, h.b1, h.b2)
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::render::sampler::Rng;

    fn scene_with_triangles(tris: &[[DVec3; 3]]) -> Scene {
        let mut positions = Vec::new();
        let mut triangles = Vec::new();
        for t in tris {
            let b = positions.len() as u32;
            positions.extend_from_slice(t);
            triangles.push([b, b + 1, b + 2]);
        }
        Scene {
            source: "test".into(),
            materials: vec![],
            meshes: vec![crate::scene::Mesh {
                name: "m".into(),
                positions,
                triangles,
                normals: vec![],
                uvs: vec![],
                material: None,
                emission: None,
            }],
            textures: vec![],
            cameras: vec![],
            environment: None,
            sun: None,
            facade: None,
            warnings: vec![],
            light_sampler: Default::default(),
        }
    }

    /// A hit's normal, material and light (read from the triangle data its test loaded)
    /// are its triangle's info, bit for bit, whichever mesh it came from.
    #[test]
    fn hits_bring_their_triangles_info() {
        let mut rng = Rng::for_sample(5, 6, 7, 8);
        let mut r = || rng.next_f32() as f64 * 2.0 - 1.0;
        let mut scene = scene_with_triangles(&[]);
        scene.meshes.clear();
        for m in 0..3u32 {
            let soup: Vec<[DVec3; 3]> = (0..400)
                .map(|_| {
                    let c = DVec3::new(r(), r(), r()) * 10.0;
                    [0, 1, 2].map(|_| c + DVec3::new(r(), r(), r()))
                })
                .collect();
            let mut mesh = scene_with_triangles(&soup).meshes.remove(0);
            mesh.material = (m != 0).then_some(m - 1);
            mesh.emission = (m == 2).then_some(glam::Vec3::ONE);
            scene.meshes.push(mesh);
        }
        let g = Geometry::build(&scene, DVec3::ZERO);
        let mut hits = 0;
        for _ in 0..3000 {
            let o = Vec3A::new(r() as f32, r() as f32, r() as f32) * (10.0 * g.scale as f32);
            let d = Vec3A::new(r() as f32, r() as f32, r() as f32).normalize();
            if let Some(h) = g.intersect(o, d, 0.0, f32::INFINITY) {
                hits += 1;
                let info = g.info[h.prim as usize];
                assert_eq!(h.normal.to_array(), g.normal(h.prim).to_array());
                assert_eq!((h.material, h.light), (info.material, info.light));
            }
        }
        assert!(hits > 500, "{hits} hits");
        assert!(g.info.iter().any(|i| i.light != NO_INDEX));
    }

    /// pbrt's shapes_test idea: rays spawned from random hit points on random triangles,
    /// at every scale, never hit the triangle they leave from (offset origin, and the
    /// triangle itself excluded as the renderer does).
    #[test]
    fn spawned_rays_never_hit_their_own_surface() {
        let mut hits = 0;
        let mut rng = Rng::for_sample(1, 2, 3, 4);
        let mut r = || rng.next_f32() as f64 * 2.0 - 1.0;
        for scale in [1e-3, 1.0, 1e3, 1e5] {
            for _ in 0..300 {
                let centre = DVec3::new(r(), r(), r()) * scale * 10.0;
                let tri = [0, 1, 2].map(|_| centre + DVec3::new(r(), r(), r()) * scale);
                let scene = scene_with_triangles(&[tri]);
                let g = Geometry::build(&scene, DVec3::ZERO);
                if g.triangle_count() == 0 {
                    continue;
                }
                let n = g.normal(0);
                // Aim at a random point of the triangle from a point in front of it.
                let (u, v) = ((r() * 0.5 + 0.5) as f32, (r() * 0.5 + 0.5) as f32);
                let (u, v) = if u + v > 1.0 {
                    (1.0 - u, 1.0 - v)
                } else {
                    (u, v)
                };
                let [a, b, c] = g.vertices(0);
                let target = a * (1.0 - u - v) + b * u + c * v;
                // A step of the triangle's own size, in local units (world x g.scale).
                let from = target + n * ((scale * g.scale) as f32);
                let dir = (target - from).normalize();
                // Barycentrics this close to an edge may miss by rounding; those aside, the
                // ray must hit.
                let Some(hit) = g.intersect(from, dir, 0.0, f32::INFINITY) else {
                    assert!(
                        u.min(v).min(1.0 - u - v) < 1e-3,
                        "a ray aimed inside the triangle missed it"
                    );
                    continue;
                };
                hits += 1;
                for _ in 0..10 {
                    let w = Vec3A::new(r() as f32, r() as f32, r() as f32).normalize();
                    let o = offset_ray_origin(hit.p, hit.p_error, n, w);
                    assert!(
                        g.intersect_from(o, w, 0.0, f32::INFINITY, hit.prim)
                            .is_none(),
                        "self-hit at scale {scale}"
                    );
                }
            }
        }
        assert!(hits > 1000, "only {hits} of 1200 aimed rays hit");
    }

    #[test]
    fn rounding_away_steps_one_float_in_the_offsets_direction() {
        let values = [
            0.0f32,
            -0.0,
            1.0,
            -1.0,
            1e-40,
            -1e-40,
            f32::MIN_POSITIVE,
            3.5e6,
            -7.25e-3,
            f32::MAX / 2.0,
        ];
        for &v in &values {
            for &o in &[1.0f32, -1.0, 0.0, -0.0] {
                let got = round_away(Vec3A::splat(v), Vec3A::new(o, -o, 0.0));
                let want = |o: f32| {
                    if o > 0.0 {
                        next_float_up(v)
                    } else if o < 0.0 {
                        next_float_down(v)
                    } else {
                        v
                    }
                };
                for (axis, o) in [o, -o, 0.0].into_iter().enumerate() {
                    assert_eq!(
                        got[axis].to_bits(),
                        want(o).to_bits(),
                        "value {v:e}, offset {o}"
                    );
                }
            }
        }
    }

    #[test]
    fn barycentric_hit_point_agrees_with_ray_point() {
        let scene = scene_with_triangles(&[[
            DVec3::new(-1.0, -1.0, 0.0),
            DVec3::new(2.0, -1.0, 0.0),
            DVec3::new(-1.0, 3.0, 0.0),
        ]]);
        let g = Geometry::build(&scene, DVec3::ZERO);
        let o = Vec3A::new(0.25, 0.5, 5.0);
        let d = Vec3A::new(0.1, -0.05, -1.0).normalize();
        let hit = g.intersect(o, d, 0.0, f32::INFINITY).unwrap();
        // Local units are world units times g.scale (2^18 here): compare relative to it.
        let tol = 1e-6 * g.scale as f32;
        assert!(
            (hit.p - (o + d * hit.t)).length() < tol,
            "{:?} vs {:?}",
            hit.p,
            o + d * hit.t
        );
    }
}
