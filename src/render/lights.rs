//! The scene's lights, behind one interface in the manner of pbrt-v4's `Light`: emissive
//! triangles (chosen by a light tree, or by power), the environment (constant, or a
//! lat-long map importance-sampled by luminance), the sun (a cone of directions) and the
//! Facade ([`super::facade_light`]).
//!
//! The integrator meets a light in three ways, served by the same four operations on
//! every kind (a kind answers zero or `None` where a question does not apply to it), so
//! `trace` never asks which kind it has:
//!
//! - A ray escaped: every infinite light (`Lights::infinite`) gives [`Light::le`], its
//!   radiance along the ray and the pdf of the direction together (pbrt's `Le` and
//!   `PDF_Li`, in one call because the map's pdf needs the (u, v) its lookup computes).
//! - A ray hit a surface light (an emissive triangle, the Facade's mesh) from its front:
//!   [`Light::l`] gives the radiance at the [`LightPoint`] and [`Light::pdf_li`] the density
//!   with which sampling from the previous vertex would have found it. Two calls, not one,
//!   because camera rays need no pdf and it costs a square root and a division. Lights are
//!   one-sided, and the integrator, which tests the side anyway to shade, asks only from
//!   the front.
//! - Next-event estimation: [`Lights::sample_li`] picks a light with equal probability
//!   and asks it for [`Light::sample_li`] with the rest of the uniforms.
//!
//! Among the emissive triangles, the scene's `light_sampler` chooses: a light BVH
//! ([`super::light_tree`]), which weighs each triangle by a bound of what it can send to
//! the shading point and so needs the point's normal in the [`LightContext`], or power
//! alone (an alias table, the default: the tree's build is slow on finely tessellated
//! lamps, see `scene::LightSampler`). With thousands of lamps in a city
//! the tree's choice is the one a production renderer makes (pbrt-v4, Cycles); power
//! sampling spends most shadow rays on lamps streets away.
//!
//! The kinds are an enum matched in each operation: static dispatch, no vtable in the
//! path loop, and the hot operations inline into it. On the Cornell box this costs no
//! more than the per-kind calls it replaced (callgrind, 4 spp: 3.052e9 instructions
//! against 3.063e9). A surface light made of triangles names a point by its index within
//! the light (`GeomInfo::light` for area lights, the Facade geometry's own triangle
//! index), so one [`LightPoint`] serves both.
//!
//! Every pdf is per unit solid angle and includes the probability of choosing the light.
//! pbrt-v4 keeps that probability in its light sampler and multiplies it in afterwards;
//! here each light holds it (`pmf`) and multiplies it in first, `pmf * density * d2 /
//! cos`, because that is the order of the arithmetic the renders were made with and their
//! bits depend on it (a pmf of 1/3 does not commute through the rounding).
//!
//! The Facade's mesh belongs to `Prepared` beside the lights (its BVH is also the one the
//! integrator intersects), so operations take it through [`LightContext`] rather than the
//! light owning a copy.

use super::distribution::{CellDraw, Distribution2D, RowDraw, SplitDistribution1D};
use super::facade_light::FacadeLight;
use super::geometry::{Geometry, NO_INDEX};
use super::light_tree::{LightBounds, LightTree};
use super::sampler::{sin_cos_turns, unit_f32};
use crate::scene::{Environment, LightSampler, Scene};
use glam::{Mat3A, Vec3, Vec3A, Vec4};
use std::f32::consts::PI;

/// The scene's lights, in the order the light sampler numbers them: area, environment,
/// sun, Facade.
pub struct Lights {
    lights: Vec<Light>,
    /// Where the infinite lights (environment, sun) are in `lights`.
    infinite: std::ops::Range<usize>,
}

/// One light: what it is, and the probability with which [`Lights::sample_li`] picks it.
pub(crate) struct Light {
    pmf: f32,
    kind: LightKind,
}

// A handful of lights, built once: boxing the Facade would add a pointer chase to each of
// its queries and save nothing that matters. An explicit tag (`repr(u8)`): with a niche
// in the Facade's fields instead, each dispatch decoded it first (+5 instructions).
#[allow(clippy::large_enum_variant)]
#[repr(u8)]
enum LightKind {
    Area(AreaLights),
    ConstantEnvironment(Vec3A),
    EnvironmentMap(EnvMapLight),
    Sun(SunLight),
    Facade(FacadeLight),
}

/// Where a light is sampled or evaluated from (pbrt-v4's `LightSampleContext`), with the
/// scene data a light reads besides its own: the Facade's geometry, when there is one.
///
/// `n` is the receiver's shading normal, turned to the side the path arrived from (zero:
/// no surface). The shading normal, not the geometric one, because it is the one the
/// estimator's cosine uses: a light behind it contributes nothing, so the light tree may
/// give it probability zero; behind the geometric normal a light may still be in front
/// of a bent shading normal. At an emitter hit the context is the previous vertex's, the
/// one its next-event estimation used, so the MIS pdf is the probability it had.
#[derive(Clone, Copy)]
pub(crate) struct LightContext<'a> {
    pub p: Vec3A,
    pub n: Vec3A,
    pub facade: Option<&'a Geometry>,
}

/// A point of a surface light that a ray reached: the light's triangle `tri` (its index
/// within the light), the point, and its barycentrics there.
#[derive(Debug, Clone, Copy)]
pub(crate) struct LightPoint {
    pub tri: u32,
    pub p: Vec3A,
    pub b1: f32,
    pub b2: f32,
}

/// A sampled light direction as seen from a shading point (pbrt-v4's `LightLiSample`).
#[derive(Clone, Copy)]
pub(crate) struct LightLiSample<'a> {
    pub wi: Vec3A,
    /// Distance to the sampled point; infinite for distant lights.
    pub dist: f32,
    pub li: SampledLi<'a>,
}

/// The radiance a light sample brings, or where to read it.
///
/// A sky map's texels are read only once the shadow ray has found the direction clear:
/// in an interior most are blocked. On the living room reading them at sampling time
/// cost 15% of the render, waiting on memory. Nor are they prefetched at sampling: the
/// four prefetches, wasted on every blocked ray, made the render 3% slower than none
/// (`bench_pair.py builds`, four rounds, 1.023 to 1.039).
///
/// Nor is its pdf: the density of the cell sampled is in that cell's texel (its padding
/// lane), read with the radiance, so that sampling reads only the alias table's 8-byte
/// column (`distribution::SplitColumn`), not a 16-byte one with the probabilities.
#[derive(Clone, Copy)]
pub(crate) enum SampledLi<'a> {
    /// The radiance and the solid-angle pdf (times the light's pmf).
    Known { li: Vec3A, pdf: f32 },
    /// At (u, v) of the map, in the texel `cell` (one in the sampled cell, whose padding
    /// lane holds the cell's density); the pdf is `pmf * density / (2 pi^2 sin theta)`.
    EnvironmentMap {
        map: &'a EnvMapLight,
        u: f32,
        v: f32,
        cell: u32,
        pmf: f32,
        sin_theta: f32,
    },
}

impl SampledLi<'_> {
    /// Whether the sample can bring any light before its value is read: not with a pdf
    /// of 0. A sky map's density is known only then; a cell drawn with density 0 (its
    /// probability below f32's range, never seen) then brings nothing
    /// (`weight_over_pdf(0, _)` is 0).
    #[inline]
    pub(crate) fn can_contribute(&self) -> bool {
        match *self {
            SampledLi::Known { pdf, .. } => pdf > 0.0,
            SampledLi::EnvironmentMap { .. } => true,
        }
    }

    /// The radiance and the solid-angle pdf times the light's pmf.
    #[inline]
    pub(crate) fn value(self) -> (Vec3A, f32) {
        match self {
            SampledLi::Known { li, pdf } => (li, pdf),
            SampledLi::EnvironmentMap {
                map,
                u,
                v,
                cell,
                pmf,
                sin_theta,
            } => {
                let density = map.texels[cell as usize].w;
                (
                    map.lookup(u, v),
                    pmf * density / (2.0 * PI * PI * sin_theta),
                )
            }
        }
    }
}

/// Every emissive triangle of the scene, one light chosen among them by the scene's
/// light sampler.
pub(crate) struct AreaLights {
    /// By light index, what sampling and evaluating a light reads, in one place.
    tris: Vec<LightTriangle>,
    choice: TriangleChoice,
}

/// How one of the triangles is chosen.
enum TriangleChoice {
    /// By power: the probability is each triangle's own, folded into its `density`, so
    /// the table need not hold it (8-byte columns).
    Power(SplitDistribution1D),
    /// By the light BVH: the probability depends on the receiver, `density` is 1 / area.
    Tree(LightTree),
}

/// One emissive triangle: one 64-byte cache line (as `Vec3A`s, 96 bytes and two lines),
/// since power sampling reads one at random per shadow ray.
#[repr(C, align(64))]
struct LightTriangle {
    vertices: [[f32; 3]; 3],
    normal: [f32; 3],
    emission: [f32; 3],
    /// Probability per unit area of a point on this light once it is chosen, times the
    /// probability of choosing it where that is fixed (power sampling): pmf / area.
    density: f32,
}

impl LightTriangle {
    #[inline(always)]
    fn vertices(&self) -> [Vec3A; 3] {
        self.vertices.map(Vec3A::from_array)
    }

    #[inline(always)]
    fn normal(&self) -> Vec3A {
        Vec3A::from_array(self.normal)
    }

    #[inline(always)]
    fn emission(&self) -> Vec3A {
        Vec3A::from_array(self.emission)
    }
}

pub(crate) struct EnvMapLight {
    width: usize,
    height: usize,
    /// `width` and `height` as floats, to find a texel by (u, v) without converting them.
    size: [f32; 2],
    /// Radiance in x, y, z; in w, the lane a `Vec3A` would leave as padding, the density
    /// `dist` gives the cell the texel lies in. An escaped ray's pdf, and a sky sample's,
    /// is then read from a texel its lookup reads anyway, not from the distribution (a
    /// second miss: the texels are 32 MiB).
    texels: Vec<Vec4>,
    to_world: Mat3A,
    to_local: Mat3A,
    /// Sampling over square blocks of texels, `1 << block_shift` on a side
    /// ([`sampling_blocks`]).
    dist: Distribution2D,
    block_shift: u32,
}

/// How much more variance sampling blocks of texels may cost than sampling texels: the
/// second moment of a sample of the unoccluded sky, lit by the map alone, at most this
/// fraction above the one drawn texel by texel ([`sampling_blocks`]).
const MAX_SECOND_MOMENT_GAIN: f64 = 0.01;

/// The largest blocks tried, as a shift: 32x32 texels.
const MAX_BLOCK_SHIFT: u32 = 5;

/// The sky map's sampling weights summed over square blocks of texels, and the blocks'
/// side as a shift. The side doubles (while it divides both sides of the `w` x `h` map,
/// up to `1 << max_shift`) until a sample of the sky's own light would have a second
/// moment more than `max_gain` above sampling by the texels' `weights`; `squares` is that
/// integrand squared, (luminance times sin theta)^2 per texel (in renders:
/// [`MAX_BLOCK_SHIFT`], [`MAX_SECOND_MOMENT_GAIN`]). The first doubling that fails ends
/// the search, so a small bright source keeps blocks no larger than its glow of a few
/// texels. Power-of-two blocks keep a texel's cell exact: u times the width is u times
/// the block count, scaled by the block's side without rounding.
///
/// Why blocks: the alias table reads a column uniformly within the drawn row, so a sky
/// sample's read is random over the whole table, and over a sky lit evenly the rows are
/// too (the living room's: 90% of the light in 513 of 1024 rows, and in a million of its
/// two million texels). At 2048x1024 that table is 16 MiB, far over a core's cache; in
/// 8x8 blocks it is 256 KiB, for a second moment 0.8% higher (2.1% at 16x16). The texels
/// themselves, read for the radiance, stay as they are: only where samples go changes.
fn sampling_blocks(
    mut squares: Vec<f64>,
    weights: Vec<f64>,
    (w, h): (usize, usize),
    max_shift: u32,
    max_gain: f64,
) -> (u32, Vec<f64>) {
    // The second moment is the sum over texels of radiance^2 / p, p the texel's
    // probability: its block's weight spread evenly over the block's texels, over the
    // total weight (the same at every shift, so the ratio of two moments cancels it).
    // Within a block p is one number, so the sum is over blocks of the block's summed
    // squares times its texel count over its weight: one pass over the texels, then
    // sums of four at each doubling.
    let moment = |squares: &[f64], blocks: &[f64], shift: u32| -> f64 {
        let texels_per_block = (1u64 << (2 * shift)) as f64;
        squares
            .iter()
            .zip(blocks)
            .filter(|(f2, _)| **f2 > 0.0)
            .map(|(f2, b)| f2 * texels_per_block / b)
            .sum()
    };
    // Each block of side 2 in a `2 bw` x `2 bh` grid, summed.
    let coarsen = |finer: &[f64], (bw, bh): (usize, usize)| -> Vec<f64> {
        let fw = 2 * bw;
        (0..bw * bh)
            .map(|j| {
                let (x, y) = (2 * (j % bw), 2 * (j / bw));
                finer[y * fw + x]
                    + finer[y * fw + x + 1]
                    + finer[(y + 1) * fw + x]
                    + finer[(y + 1) * fw + x + 1]
            })
            .collect()
    };
    let by_texel = moment(&squares, &weights, 0);
    let mut chosen = (0, weights);
    if !(by_texel > 0.0 && by_texel.is_finite()) {
        return chosen;
    }
    for shift in 1..=max_shift {
        let (bw, bh) = (w >> shift, h >> shift);
        if bw << shift != w || bh << shift != h {
            break;
        }
        let blocks = coarsen(&chosen.1, (bw, bh));
        squares = coarsen(&squares, (bw, bh));
        if moment(&squares, &blocks, shift) > by_texel * (1.0 + max_gain) {
            break;
        }
        chosen = (shift, blocks);
    }
    chosen
}

/// What [`Lights::draw`] drew for [`Lights::sample_li`] to go on from.
#[derive(Clone, Copy)]
pub(crate) struct LightDraw {
    /// The light chosen and `u[0]` rescaled; None without lights.
    choice: Option<(usize, f64)>,
    u: [f64; 3],
    /// A sky map's row, when the light chosen is one.
    row: Option<RowDraw>,
}

pub(crate) struct SunLight {
    dir: Vec3A,
    radiance: Vec3A,
    cos_max: f32,
    /// 1 - cos_max, computed without cancellation (the real sun's is ~1e-5).
    one_minus_cos_max: f32,
    tangent: Vec3A,
    bitangent: Vec3A,
}

#[inline]
pub(crate) fn luminance(c: Vec3A) -> f32 {
    0.2126 * c.x + 0.7152 * c.y + 0.0722 * c.z
}

/// An orthonormal basis around unit `n` (Duff et al. 2017).
#[inline]
pub(crate) fn basis(n: Vec3A) -> (Vec3A, Vec3A) {
    let sign = 1f32.copysign(n.z);
    let a = -1.0 / (sign + n.z);
    let b = n.x * n.y * a;
    (
        Vec3A::new(1.0 + sign * n.x * n.x * a, sign * b, -sign * n.x),
        Vec3A::new(b, sign + n.y * n.y * a, -n.y),
    )
}

fn triangle_area(v: [Vec3A; 3]) -> f32 {
    0.5 * (v[1] - v[0]).cross(v[2] - v[0]).length()
}

impl Lights {
    pub(crate) fn build(scene: &Scene, geometry: &Geometry, facade: Option<&Geometry>) -> Lights {
        let area = AreaLights::build(scene, geometry);
        let env = scene.environment.as_ref().and_then(|e| match e {
            Environment::Constant(c) => {
                (c.max_element() > 0.0).then(|| LightKind::ConstantEnvironment(Vec3A::from(*c)))
            }
            Environment::Map(m) => EnvMapLight::build(m).map(LightKind::EnvironmentMap),
        });
        let sun = scene
            .sun
            .as_ref()
            .filter(|s| s.radiance.max_element() > 0.0)
            .map(|s| {
                let dir = Vec3A::from(s.direction.as_vec3()).normalize();
                let half = s.cos_half_angle.acos();
                let (tangent, bitangent) = basis(dir);
                SunLight {
                    dir,
                    radiance: Vec3A::from(s.radiance),
                    cos_max: s.cos_half_angle as f32,
                    one_minus_cos_max: (2.0 * (half / 2.0).sin().powi(2)) as f32,
                    tangent,
                    bitangent,
                }
            });
        let facade_light = match (&scene.facade, facade) {
            (Some(f), Some(g)) => FacadeLight::build(&f.asset, g),
            _ => None,
        };
        let kinds: Vec<LightKind> = [
            area.map(LightKind::Area),
            env,
            sun.map(LightKind::Sun),
            facade_light.map(LightKind::Facade),
        ]
        .into_iter()
        .flatten()
        .collect();
        // Each light is picked with equal probability.
        let pmf = 1.0 / kinds.len() as f32;
        let lights: Vec<Light> = kinds.into_iter().map(|kind| Light { pmf, kind }).collect();
        let first = lights.iter().position(Light::is_infinite);
        let count = lights.iter().filter(|l| l.is_infinite()).count();
        let infinite = first.map_or(0..0, |i| i..i + count);
        debug_assert!(lights[infinite.clone()].iter().all(Light::is_infinite));
        Lights { lights, infinite }
    }

    /// The lights a ray that escapes the scene reaches.
    #[inline]
    pub(crate) fn infinite(&self) -> &[Light] {
        &self.lights[self.infinite.clone()]
    }

    /// The light the geometry's emissive triangles belong to (`GeomInfo::light` is the
    /// index of a triangle within it).
    #[inline]
    pub(crate) fn area(&self) -> Option<&Light> {
        self.lights
            .first()
            .filter(|l| matches!(l.kind, LightKind::Area(_)))
    }

    /// The light the Facade's mesh is (every triangle of the Facade geometry).
    #[inline]
    pub(crate) fn facade(&self) -> Option<&Light> {
        self.lights
            .last()
            .filter(|l| matches!(l.kind, LightKind::Facade(_)))
    }

    /// Bytes the light sampler holds beyond the lights themselves (the light tree, or
    /// power sampling's alias table).
    pub fn sampler_memory_bytes(&self) -> usize {
        self.lights
            .iter()
            .map(|l| match &l.kind {
                LightKind::Area(a) => a.sampler_memory_bytes(),
                _ => 0,
            })
            .sum()
    }

    /// Bytes a sky map's light holds: its own copy of the texels (with each one's
    /// density) and its sampling tables. The scene's texels are counted with the scene.
    pub fn environment_memory_bytes(&self) -> usize {
        self.lights
            .iter()
            .map(|l| match &l.kind {
                LightKind::EnvironmentMap(m) => m.memory_bytes(),
                _ => 0,
            })
            .sum()
    }

    /// Seconds the light tree took to build (0 without one).
    pub fn tree_build_seconds(&self) -> f64 {
        match self.area().map(|l| &l.kind) {
            Some(LightKind::Area(AreaLights {
                choice: TriangleChoice::Tree(t),
                ..
            })) => t.build_seconds,
            _ => 0.0,
        }
    }

    /// The part of SampleLi that needs no shading point, done with `u` before the ray
    /// that finds the point is traced, so that what the rest will read can load
    /// meanwhile: the light chosen (uniformly: `u[0]` picks it and, rescaled, serves it
    /// again, an area light's triangle, a Facade face), a sky map's row (its marginal
    /// sampled with `u[2]`) and the start of loading its column (the map's alias table is
    /// read at random: 16 MiB by texel at 2048x1024, 256 KiB in 8x8 blocks), or power
    /// sampling's column among the emissive triangles and the triangle it names unless
    /// its alias is taken (the demo street's 1.3M lamp triangles are 10 MiB of columns
    /// and 100 MiB of triangles). The uniforms are f64
    /// with 53 random bits ([`super::sampler::Rng::next_f64`]): an f32's 24 run out in
    /// large tables (`distribution::column_of`).
    ///
    /// The sky map's column still costs the living room: with the table made cache-resident
    /// (every row read from the first sixteen: a wrong image, an upper bound) the render
    /// ran 1.069x, and without the prefetch 0.88x (`bench_pair.py builds`, four rounds, Zen
    /// 5 VM, 2026-12-24; the changed side also counted node visits, so if anything the
    /// effects are larger). Tried and not kept, the same way: drawing a bounce ahead, so
    /// that the prefetch has two traces to land instead of one: living room 1.027x and
    /// 1.020x, but the Cornell box 0.986x (six rounds; against Mitsuba 0.996x where the
    /// build before gave 1.018x), from the extra draw per path. Three ahead: no more. Doing
    /// it only where a sky map is, by a flag, a const generic `trace` or a const generic
    /// `render_row`, lost the gain (living room 0.975x to 0.998x) and cost the Cornell box
    /// 2% to 4% (with the generics, whose Cornell-box instance is the old code, from code
    /// layout alone). Looking the next bounce's uniforms up ahead in the stream instead (a
    /// copy of the generator stepped past the bounce's direction and roulette draws, which
    /// leaves the images as they were) gave 0.999x and 0.990x.
    ///
    /// Kept (2026-12-24, third session): a smaller table. A sample reads an 8-byte column
    /// (`keep` and `alias`: 16 MiB for the sky) instead of 16 bytes with both bins'
    /// probabilities (32 MiB); the density of the cell drawn is read from its texel with
    /// the radiance, only for a shadow ray that found the sky (`SampledLi`). The images
    /// are the same bytes; the living room ran 1.081x side by side (eight rounds, every
    /// one faster: 1.02 to 1.30).
    ///
    /// Inlined by force: called for camera rays and for the rays of bounces, it was left a
    /// call, and its draw went through memory.
    #[inline(always)]
    pub(crate) fn draw(&self, u: [f64; 3]) -> LightDraw {
        let choice = self.choose(u[0]);
        let mut row = None;
        if let Some((k, u_rest)) = choice {
            match &self.lights[k].kind {
                LightKind::EnvironmentMap(m) => {
                    let r = m.dist.draw_row(u[2]);
                    m.dist.prefetch_in_row(r, u[1]);
                    row = Some(r);
                }
                LightKind::Area(a) => a.prefetch_sample(u_rest),
                _ => {}
            }
        }
        LightDraw { choice, u, row }
    }

    /// SampleLi: a direction towards a light from `ctx.p`, going on from `draw`
    /// ([`Lights::draw`]); `u[1]` and `u[2]` choose the point or direction.
    #[inline]
    pub(crate) fn sample_li(
        &self,
        ctx: LightContext,
        draw: LightDraw,
    ) -> Option<LightLiSample<'_>> {
        let (k, u_rest) = draw.choice?;
        let light = &self.lights[k];
        match (&light.kind, draw.row) {
            (LightKind::EnvironmentMap(m), Some(row)) => {
                m.sample_li_in_row(light.pmf, row, draw.u[1])
            }
            _ => light.sample_li(ctx, [u_rest, draw.u[1], draw.u[2]]),
        }
    }

    /// The light `u` picks, uniformly, and `u` rescaled to serve again.
    #[inline(always)]
    fn choose(&self, u: f64) -> Option<(usize, f64)> {
        let n = self.lights.len();
        match n {
            0 => return None,
            // The usual case (one sky, or one kind of emitter): the same result without
            // a saturating conversion, twice a bounce.
            1 => return Some((0, u.min(1.0 - f64::EPSILON))),
            _ => {}
        }
        let scaled = u * n as f64;
        // In usize, so that `k < n` is evident and the index needs no bounds check.
        let k = (scaled as u32 as usize).min(n - 1);
        Some((k, (scaled - k as f64).min(1.0 - f64::EPSILON)))
    }
}

impl Light {
    /// Whether the light is at infinity (reached by rays that escape), not a surface.
    pub(crate) fn is_infinite(&self) -> bool {
        matches!(
            self.kind,
            LightKind::ConstantEnvironment(_) | LightKind::EnvironmentMap(_) | LightKind::Sun(_)
        )
    }

    /// Le: the radiance an infinite light sends back along an escaped ray of direction
    /// `w` (unit), with the pdf of sampling `w`. `None` where it sends none (outside the
    /// sun's disk) and for surface lights.
    #[inline]
    pub(crate) fn le(&self, w: Vec3A) -> Option<(Vec3A, f32)> {
        match &self.kind {
            LightKind::ConstantEnvironment(c) => Some((*c, self.pmf / (4.0 * PI))),
            LightKind::EnvironmentMap(m) => Some(m.le(self.pmf, w)),
            LightKind::Sun(s) => s.le(self.pmf, w),
            LightKind::Area(_) | LightKind::Facade(_) => None,
        }
    }

    /// L: the radiance leaving point `at` of a surface light, front side (zero for
    /// infinite lights).
    #[inline]
    pub(crate) fn l(&self, at: &LightPoint) -> Vec3A {
        match &self.kind {
            LightKind::Area(a) => a.tris[at.tri as usize].emission(),
            LightKind::Facade(f) => f.radiance(at.tri, at.b1, at.b2),
            _ => Vec3A::ZERO,
        }
    }

    /// PDF_Li: the solid-angle density with which `sample_li` from `ctx.p` chooses point
    /// `at` of a surface light (zero for infinite lights).
    #[inline]
    pub(crate) fn pdf_li(&self, ctx: LightContext, at: &LightPoint) -> f32 {
        match &self.kind {
            LightKind::Area(a) => a.pdf_li(self.pmf, ctx, at.tri, at.p),
            LightKind::Facade(f) => ctx
                .facade
                .map_or(0.0, |g| f.pdf_li(g, self.pmf, ctx.p, at.tri, at.p)),
            _ => 0.0,
        }
    }

    /// SampleLi: a direction towards the light from `ctx.p`, with three uniforms.
    #[inline]
    pub(crate) fn sample_li(&self, ctx: LightContext, u: [f64; 3]) -> Option<LightLiSample<'_>> {
        match &self.kind {
            LightKind::Area(a) => a.sample_li(self.pmf, ctx, u),
            LightKind::ConstantEnvironment(c) => Some(sample_constant_environment(
                *c,
                self.pmf,
                unit_f32(u[1]),
                unit_f32(u[2]),
            )),
            LightKind::EnvironmentMap(m) => m.sample_li(self.pmf, u[1], u[2]),
            LightKind::Sun(s) => Some(s.sample_li(self.pmf, unit_f32(u[1]), unit_f32(u[2]))),
            LightKind::Facade(f) => f.sample_li(ctx.facade?, self.pmf, ctx.p, u),
        }
    }
}

impl AreaLights {
    fn build(scene: &Scene, geometry: &Geometry) -> Option<AreaLights> {
        let mut prims = Vec::new();
        let mut emission = Vec::new();
        let mut area = Vec::new();
        for (i, info) in geometry.info.iter().enumerate() {
            if info.light == NO_INDEX {
                continue;
            }
            debug_assert_eq!(info.light as usize, prims.len());
            let e = Vec3A::from(
                scene.meshes[info.mesh as usize]
                    .emission
                    .unwrap_or(Vec3::ZERO),
            );
            prims.push(i as u32);
            emission.push(e);
            area.push(triangle_area(geometry.vertices(i as u32)));
        }
        (!prims.is_empty()).then(|| {
            let power: Vec<f64> = emission
                .iter()
                .zip(&area)
                .map(|(e, a)| (luminance(*e) as f64).max(1e-30) * *a as f64)
                .collect();
            let mut tris: Vec<LightTriangle> = super::memory::vec_on_huge_pages(prims.len());
            tris.extend(prims.iter().enumerate().map(|(k, &prim)| LightTriangle {
                vertices: geometry.vertices(prim).map(|v| v.to_array()),
                normal: geometry.normal(prim).to_array(),
                emission: emission[k].to_array(),
                density: 1.0 / area[k],
            }));
            let choice = match scene.light_sampler {
                LightSampler::Power => {
                    let (dist, pmf) = SplitDistribution1D::new(&power);
                    for (k, t) in tris.iter_mut().enumerate() {
                        // pmf / area, the division the renders before the tree made.
                        t.density = pmf[k] / area[k];
                    }
                    TriangleChoice::Power(dist)
                }
                LightSampler::Tree => {
                    let bounds: Vec<LightBounds> = tris
                        .iter()
                        .zip(&power)
                        .map(|(t, p)| LightBounds::triangle(t.vertices(), t.normal(), *p))
                        .collect();
                    TriangleChoice::Tree(LightTree::build(&bounds).expect("lights exist"))
                }
            };
            AreaLights { tris, choice }
        })
    }

    fn sampler_memory_bytes(&self) -> usize {
        match &self.choice {
            TriangleChoice::Power(d) => d.memory_bytes(),
            TriangleChoice::Tree(t) => t.memory_bytes(),
        }
    }

    /// See [`Lights::prefetch_sample_li`]: `u` is the one `sample_li` will be given first.
    #[inline]
    fn prefetch_sample(&self, u: f64) {
        // A few thousand triangles stay in cache: the prefetch would be instructions spent.
        if let TriangleChoice::Power(dist) = &self.choice
            && self.tris.len() > 1 << 14
        {
            let column = dist.prefetch_sample(u);
            super::memory::prefetch(&self.tris[column]);
        }
    }

    #[inline]
    fn sample_li(&self, pmf: f32, ctx: LightContext, u: [f64; 3]) -> Option<LightLiSample<'_>> {
        let p = ctx.p;
        // Power sampling's probability is in `density` already: times 1 is exact.
        let (k, choose) = match &self.choice {
            TriangleChoice::Power(dist) => (dist.sample(u[0]).0, 1.0),
            TriangleChoice::Tree(tree) => tree.sample(p, ctx.n, u[0]),
        };
        let light = &self.tris[k];
        let [v0, v1, v2] = light.vertices();
        let su = unit_f32(u[1]).sqrt();
        let (b0, b1) = (1.0 - su, unit_f32(u[2]) * su);
        let q = v0 * b0 + v1 * b1 + v2 * (1.0 - b0 - b1);
        let d = q - p;
        let d2 = d.length_squared();
        if d2 <= 0.0 || !d2.is_finite() {
            return None;
        }
        let dist = d2.sqrt();
        let wi = d / dist;
        let cos_light = -wi.dot(light.normal());
        if cos_light <= 0.0 {
            return None;
        }
        let pdf = pmf * (choose * light.density) * d2 / cos_light;
        Some(LightLiSample {
            wi,
            dist,
            li: SampledLi::Known {
                li: light.emission(),
                pdf,
            },
        })
    }

    /// Solid-angle pdf with which `sample_li` chooses the point `q` of triangle `k`, seen
    /// from `ctx`.
    #[inline]
    fn pdf_li(&self, pmf: f32, ctx: LightContext, k: u32, q: Vec3A) -> f32 {
        let d = q - ctx.p;
        let d2 = d.length_squared();
        let light = &self.tris[k as usize];
        let cos_light = -(d / d2.sqrt()).dot(light.normal());
        if cos_light <= 0.0 {
            return 0.0;
        }
        let choose = match &self.choice {
            TriangleChoice::Power(_) => 1.0,
            TriangleChoice::Tree(tree) => tree.pmf(ctx.p, ctx.n, k as usize),
        };
        pmf * (choose * light.density) * d2 / cos_light
    }
}

fn sample_constant_environment(c: Vec3A, pmf: f32, u1: f32, u2: f32) -> LightLiSample<'static> {
    let z = 1.0 - 2.0 * u1;
    let r = (1.0 - z * z).max(0.0).sqrt();
    let (sin_phi, cos_phi) = sin_cos_turns(u2);
    let wi = Vec3A::new(r * cos_phi, r * sin_phi, z);
    LightLiSample {
        wi,
        dist: f32::INFINITY,
        li: SampledLi::Known {
            li: c,
            pdf: pmf / (4.0 * PI),
        },
    }
}

impl EnvMapLight {
    fn build(m: &crate::scene::EnvironmentMap) -> Option<EnvMapLight> {
        Self::build_with(m, MAX_BLOCK_SHIFT, MAX_SECOND_MOMENT_GAIN)
    }

    /// `build`, with blocks of at most `1 << max_shift` texels a side, coarsened while the
    /// second moment stays within `max_gain` ([`sampling_blocks`]).
    fn build_with(
        m: &crate::scene::EnvironmentMap,
        max_shift: u32,
        max_gain: f64,
    ) -> Option<EnvMapLight> {
        let (w, h) = (m.width, m.height);
        let luminances: Vec<f32> = m
            .texels
            .iter()
            .map(|t| luminance(Vec3A::from(*t)))
            .collect();
        // Weight each texel by the brightest of its 3x3 neighbourhood (u wraps, v clamps):
        // bilinear lookups reach one texel out, and the pdf must be positive wherever the
        // radiance is. A maximum is separable: across each row's neighbours, then down the
        // columns (nine reads a texel with index wrapping were 4% of the living room's
        // 1 spp benchmark, callgrind).
        let mut across = vec![0f32; w * h];
        for (row, out) in luminances.chunks_exact(w).zip(across.chunks_exact_mut(w)) {
            for x in 0..w {
                let left = if x == 0 { w - 1 } else { x - 1 };
                let right = if x + 1 == w { 0 } else { x + 1 };
                out[x] = row[left].max(row[x]).max(row[right]);
            }
        }
        let mut squares = vec![0f64; w * h];
        let mut weights = vec![0f64; w * h];
        for y in 0..h {
            let sin_theta = ((y as f64 + 0.5) / h as f64 * std::f64::consts::PI).sin();
            let (up, down) = (y.saturating_sub(1), (y + 1).min(h - 1));
            for x in 0..w {
                let m = across[up * w + x]
                    .max(across[y * w + x])
                    .max(across[down * w + x])
                    .max(0.0);
                weights[y * w + x] = m as f64 * sin_theta;
                let radiance = luminances[y * w + x] as f64 * sin_theta;
                squares[y * w + x] = radiance * radiance;
            }
        }
        let (block_shift, blocks) = sampling_blocks(squares, weights, (w, h), max_shift, max_gain);
        let dist = Distribution2D::new(&blocks, w >> block_shift, h >> block_shift);
        if dist.total() <= 0.0 {
            return None;
        }
        let mut texels = super::memory::vec_on_huge_pages(w * h);
        texels.extend(m.texels.iter().enumerate().map(|(i, t)| {
            t.extend(dist.cell_density((i % w) >> block_shift, (i / w) >> block_shift))
        }));
        let to_world = Mat3A::from(m.to_world.as_mat3());
        Some(EnvMapLight {
            width: w,
            height: h,
            size: [w as f32, h as f32],
            texels,
            to_world,
            to_local: to_world.transpose(),
            dist,
            block_shift,
        })
    }

    fn sample_li(&self, pmf: f32, u1: f64, u2: f64) -> Option<LightLiSample<'_>> {
        self.sample_li_in_row(pmf, self.dist.draw_row(u2), u1)
    }

    fn memory_bytes(&self) -> usize {
        self.texels.len() * size_of::<Vec4>() + self.dist.memory_bytes()
    }

    /// `sample_li(pmf, u1, _)` in the row its `u2` drew.
    ///
    /// Inlined by force: once it also found the sample's texel ([`EnvMapLight::texel_of`])
    /// it was left a call, and the living room's render traced 1.5% more instructions
    /// than with it inlined (callgrind, 1 spp).
    #[inline(always)]
    fn sample_li_in_row(&self, pmf: f32, row: RowDraw, u1: f64) -> Option<LightLiSample<'_>> {
        let drawn = self.dist.sample_cell_in_row(row, u1);
        let [u, v] = drawn.uv;
        // theta = v pi and phi = u 2 pi, in turns: no libm call (sinf was 2% of the
        // living room's render).
        let (sin_theta, cos_theta) = sin_cos_turns(v * 0.5);
        if sin_theta <= 0.0 {
            return None;
        }
        let (sin_phi, cos_phi) = sin_cos_turns(u);
        let local = Vec3A::new(sin_theta * sin_phi, cos_theta, -sin_theta * cos_phi);
        let wi = (self.to_world * local).normalize();
        Some(LightLiSample {
            wi,
            dist: f32::INFINITY,
            li: SampledLi::EnvironmentMap {
                map: self,
                u,
                v,
                cell: self.texel_of(drawn) as u32,
                pmf,
                sin_theta,
            },
        })
    }

    /// Radiance in direction `d`, and the pdf of sampling it.
    #[inline]
    fn le(&self, pmf: f32, d: Vec3A) -> (Vec3A, f32) {
        let local = self.to_local * d;
        let u = (local.x.atan2(-local.z) / (2.0 * PI)).rem_euclid(1.0);
        let v = local.y.clamp(-1.0, 1.0).acos() / PI;
        let sin_theta = (1.0 - local.y * local.y).max(0.0).sqrt();
        let pdf = if sin_theta > 0.0 {
            // The texel at (u, v), in the cell `dist.pdf(u, v)` would read (power-of-two
            // blocks scale u exactly, [`sampling_blocks`]).
            let at =
                |t: f32, n: f32, last: usize| ((t.min(1.0 - f32::EPSILON) * n) as usize).min(last);
            let [w, h] = self.size;
            let texel = at(v, h, self.height - 1) * self.width + at(u, w, self.width - 1);
            let density = self.texels[texel].w;
            pmf * density / (2.0 * PI * PI * sin_theta)
        } else {
            0.0
        };
        (self.lookup(u, v), pdf)
    }

    /// The texel a sample of `dist` lies in, found from its place in its cell rather than
    /// from (u, v), whose rounding can put it on the cell's far border: so the texel is
    /// always in the sampled cell, and its padding lane holds that cell's density.
    #[inline(always)]
    fn texel_of(&self, drawn: CellDraw) -> usize {
        let s = self.block_shift;
        // `within` is in [0, 1), so the product is below the block's side.
        let side = (1u32 << s) as f32;
        let at = |cell: usize, within: f32| (cell << s) + (within * side) as u32 as usize;
        at(drawn.cell[1], drawn.within[1]) * self.width + at(drawn.cell[0], drawn.within[0])
    }

    /// The texels a bilinear lookup at (u, v) in [0,1]^2 reads (top left, top right,
    /// bottom left, bottom right) and its weights; texel centres at half-integers, u
    /// wraps.
    #[inline(always)]
    fn footprint(&self, u: f32, v: f32) -> ([usize; 4], f32, f32) {
        let (w, h) = (self.width as i32, self.height as i32);
        let x = u * w as f32 - 0.5;
        let y = v * h as f32 - 0.5;
        let (x0, y0) = (x.floor(), y.floor());
        let (fx, fy) = (x - x0, y - y0);
        // u in [0, 1] puts the left column in [-1, w - 1], so u wraps by selects: the
        // `rem_euclid` this replaced was two integer divisions a lookup, and a lookup
        // runs up to three times a bounce. The clamp keeps any other u in the map.
        let left = (x0 as i32).clamp(-1, w - 1);
        let right = if left + 1 == w { 0 } else { left + 1 } as usize;
        let left = if left < 0 { w - 1 } else { left } as usize;
        let yi = |j: i32| j.clamp(0, h - 1) as usize * self.width;
        let y0 = y0 as i32;
        let (top, bottom) = (yi(y0), yi(y0 + 1));
        (
            [top + left, top + right, bottom + left, bottom + right],
            fx,
            fy,
        )
    }

    /// Bilinear lookup at (u, v) in [0,1]^2.
    #[inline]
    fn lookup(&self, u: f32, v: f32) -> Vec3A {
        let ([tl, tr, bl, br], fx, fy) = self.footprint(u, v);
        let t = |i: usize| Vec3A::from_vec4(self.texels[i]);
        let top = t(tl) * (1.0 - fx) + t(tr) * fx;
        let bottom = t(bl) * (1.0 - fx) + t(br) * fx;
        top * (1.0 - fy) + bottom * fy
    }
}

impl SunLight {
    #[inline]
    fn pdf(&self) -> f32 {
        1.0 / (2.0 * PI * self.one_minus_cos_max)
    }

    /// Radiance in direction `d` (none outside the disk), and the pdf.
    #[inline]
    fn le(&self, pmf: f32, d: Vec3A) -> Option<(Vec3A, f32)> {
        (d.dot(self.dir) >= self.cos_max).then(|| (self.radiance, pmf * self.pdf()))
    }

    fn sample_li(&self, pmf: f32, u1: f32, u2: f32) -> LightLiSample<'static> {
        let one_minus_cos = u1 * self.one_minus_cos_max;
        let cos_theta = 1.0 - one_minus_cos;
        let sin_theta = (one_minus_cos * (2.0 - one_minus_cos)).max(0.0).sqrt();
        let (sin_phi, cos_phi) = sin_cos_turns(u2);
        let wi = (self.dir * cos_theta
            + (self.tangent * cos_phi + self.bitangent * sin_phi) * sin_theta)
            .normalize();
        LightLiSample {
            wi,
            dist: f32::INFINITY,
            li: SampledLi::Known {
                li: self.radiance,
                pdf: pmf * self.pdf(),
            },
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::render::sampler::Rng;
    use glam::DMat3;

    /// A 64x32 map with dark rows, a black band and one bright texel, turned by a rotation.
    fn test_map() -> EnvMapLight {
        map_of(64, 32, |x, y| {
            if (x, y) == (40, 9) {
                Vec3::splat(500.0)
            } else if (20..24).contains(&x) {
                Vec3::ZERO
            } else {
                Vec3::new(0.2 + (x % 7) as f32 * 0.1, 0.5, 1.0 + (y % 5) as f32)
            }
        })
    }

    /// A 192x96 sky that brightens smoothly towards one side, with a black band: sampled
    /// in 4x4 blocks, whose second moment is 1.005 times the texels' (8x8: 1.029; the
    /// margins keep the test's choice away from the 1% bound).
    fn smooth_source() -> crate::scene::EnvironmentMap {
        source_of(192, 96, |x, y| {
            if (132..144).contains(&x) {
                Vec3::ZERO
            } else {
                let t = (x as f32 / 192.0 * std::f32::consts::TAU).cos();
                Vec3::new(1.0 + 0.3 * t, 1.2 + 0.2 * t, 2.0 + (y as f32 / 96.0))
            }
        })
    }

    fn smooth_map() -> EnvMapLight {
        EnvMapLight::build(&smooth_source()).expect("the map has light")
    }

    fn map_of(w: usize, h: usize, texel: impl Fn(usize, usize) -> Vec3) -> EnvMapLight {
        EnvMapLight::build(&source_of(w, h, texel)).expect("the map has light")
    }

    fn source_of(
        w: usize,
        h: usize,
        texel: impl Fn(usize, usize) -> Vec3,
    ) -> crate::scene::EnvironmentMap {
        crate::scene::EnvironmentMap {
            path: "test.exr".into(),
            width: w,
            height: h,
            texels: (0..w * h).map(|i| texel(i % w, i / w)).collect(),
            to_world: DMat3::from_rotation_y(0.7) * DMat3::from_rotation_x(-0.3),
        }
    }

    /// The second moment of a sample of the sky's own light (luminance times sin theta
    /// over the pdf, in map space) under `map`'s sampling, over a texel grid: exact
    /// sums over the texels, not estimates.
    fn sky_second_moment(map: &EnvMapLight) -> f64 {
        let (w, h) = (map.width, map.height);
        let mut m = 0.0;
        for y in 0..h {
            let sin_theta = ((y as f64 + 0.5) / h as f64 * std::f64::consts::PI).sin();
            for x in 0..w {
                let f = luminance(Vec3A::from_vec4(map.texels[y * w + x])) as f64 * sin_theta;
                if f > 0.0 {
                    // The density over [0,1)^2 at the texel's centre, per texel area.
                    let p = map
                        .dist
                        .pdf((x as f32 + 0.5) / w as f32, (y as f32 + 0.5) / h as f32)
                        as f64
                        / (w * h) as f64;
                    m += f * f / p;
                }
            }
        }
        m
    }

    /// A map whose light is spread smoothly is sampled in blocks, with a second moment
    /// within the bound of sampling texel by texel, where the next coarser blocks would
    /// have broken it; a one-texel sun (whose 3x3 glow straddles a block border) keeps
    /// the texels. The moments are exact sums over the
    /// texels, through each map's own `dist`.
    #[test]
    fn sky_sampling_blocks_are_as_coarse_as_the_light_allows() {
        let smooth = smooth_map();
        let s = smooth.block_shift;
        assert!((2..MAX_BLOCK_SHIFT).contains(&s), "blocks of {}", 1 << s);
        let m = smooth_source();
        let moment = |shift: u32| {
            let map = EnvMapLight::build_with(&m, shift, f64::INFINITY).unwrap();
            assert_eq!(map.block_shift, shift);
            sky_second_moment(&map)
        };
        let (fine, chosen, coarser) = (moment(0), moment(s), moment(s + 1));
        assert_eq!(chosen, sky_second_moment(&smooth));
        assert!(
            chosen <= fine * (1.0 + MAX_SECOND_MOMENT_GAIN) && chosen >= fine,
            "second moment {chosen} in blocks of {}, {fine} by texel",
            1 << s
        );
        assert!(coarser > fine * (1.0 + MAX_SECOND_MOMENT_GAIN));
        assert_eq!(
            test_map().block_shift,
            0,
            "a one-texel sun across a block border"
        );
    }

    /// A sky light's memory figure counts its copy of the texels and the tables of its
    /// blocks (not of its texels).
    #[test]
    fn sky_light_memory_counts_its_texels_and_block_tables() {
        let map = smooth_map();
        let (w, h, s) = (map.width, map.height, map.block_shift);
        assert!(s > 0);
        let (cells, rows) = ((w >> s) * (h >> s), h >> s);
        // 16-byte texels; per cell an 8-byte alias column and a 4-byte pmf; per row of
        // cells a marginal column of at most 32 bytes.
        let least = w * h * 16 + cells * 12;
        let got = map.memory_bytes();
        assert!(
            (least..=least + rows * 32).contains(&got),
            "{got} bytes for {w}x{h} texels in {cells} cells"
        );
    }

    /// A bilinear lookup's texels wrap around in u and clamp in v as the definition
    /// says (column (floor(u w - 1/2) + k) mod w, row clamped), on a grid of u and v that
    /// includes both edges, 0 and 1, and the texel centres and boundaries.
    #[test]
    fn bilinear_footprint_wraps_u_and_clamps_v() {
        let map = test_map();
        let (w, h) = (map.width as i64, map.height as i64);
        let steps = 4 * w;
        for i in 0..=steps {
            let u = i as f32 / steps as f32;
            for j in 0..=2 * h {
                let v = j as f32 / (2 * h) as f32;
                let (texels, fx, fy) = map.footprint(u, v);
                let x0 = (u * w as f32 - 0.5).floor() as i64;
                let y0 = (v * h as f32 - 0.5).floor() as i64;
                let at = |x: i64, y: i64| (y.clamp(0, h - 1) * w + x.rem_euclid(w)) as usize;
                let expected = [
                    at(x0, y0),
                    at(x0 + 1, y0),
                    at(x0, y0 + 1),
                    at(x0 + 1, y0 + 1),
                ];
                assert_eq!(texels, expected, "u {u}, v {v}");
                assert!((0.0..1.0).contains(&fx) && (0.0..1.0).contains(&fy));
            }
        }
    }

    /// The escaped ray's pdf, read from the texel's padding lane, is the distribution's
    /// own pdf to the bit; it integrates to one over the sphere; and a sampled direction
    /// finds again, through `le`, the pdf and radiance `sample_li` gave it.
    #[test]
    fn environment_map_pdf_from_texels_matches_sampling() {
        for map in [test_map(), smooth_map()] {
            pdf_from_texels_matches_sampling(&map);
        }
    }

    fn pdf_from_texels_matches_sampling(map: &EnvMapLight) {
        let pmf = 0.5;
        let mut rng = Rng::for_sample(3, 1, 4, 1);
        // Over a grid four times finer than the map's, in map space (solid angle
        // 2 pi^2 sin(theta) du dv), through `le`'s own mapping from world directions.
        let (gw, gh) = (4 * map.width, 4 * map.height);
        let mut integral = 0f64;
        for j in 0..gh {
            for i in 0..gw {
                let (u, v) = ((i as f32 + 0.5) / gw as f32, (j as f32 + 0.5) / gh as f32);
                let (theta, phi) = (v * PI, u * 2.0 * PI);
                let local = Vec3A::new(
                    theta.sin() * phi.sin(),
                    theta.cos(),
                    -theta.sin() * phi.cos(),
                );
                let d = (map.to_world * local).normalize();
                let (_, pdf) = map.le(pmf, d);
                let (lu, lv, sin_theta) = {
                    let l = map.to_local * d;
                    let lu = (l.x.atan2(-l.z) / (2.0 * PI)).rem_euclid(1.0);
                    (
                        lu,
                        l.y.clamp(-1.0, 1.0).acos() / PI,
                        (1.0 - l.y * l.y).max(0.0).sqrt(),
                    )
                };
                let expected = pmf
                    * map
                        .dist
                        .pdf(lu.min(1.0 - f32::EPSILON), lv.min(1.0 - f32::EPSILON))
                    / (2.0 * PI * PI * sin_theta);
                assert_eq!(pdf.to_bits(), expected.to_bits(), "at {d}");
                integral += (pdf / pmf * 2.0 * PI * PI * theta.sin()) as f64 / (gw * gh) as f64;
            }
        }
        assert!(
            (integral - 1.0).abs() < 1e-3,
            "pdf integrates to {integral}"
        );

        // A drawn sample's texel lies in the cell drawn, so its padding lane is that cell's
        // density, and it is the texel at (u, v) but for rounding at a texel border.
        let shift = map.block_shift;
        for _ in 0..20_000 {
            let row = map.dist.draw_row(rng.next_f64());
            let drawn = map.dist.sample_cell_in_row(row, rng.next_f64());
            let texel = map.texel_of(drawn);
            let (x, y) = (texel % map.width, texel / map.width);
            assert_eq!([x >> shift, y >> shift], drawn.cell, "texel {x}, {y}");
            let density = map.dist.cell_density(drawn.cell[0], drawn.cell[1]);
            assert_eq!(map.texels[texel].w.to_bits(), density.to_bits());
            let [u, v] = drawn.uv;
            for (t, n, at) in [(u, map.width, x), (v, map.height, y)] {
                assert!(
                    (t * n as f32 - (at as f32 + 0.5)).abs() <= 0.5 + 1e-3,
                    "{t} of {n} in texel {at}"
                );
            }
        }

        let mut mismatched = 0;
        for _ in 0..20_000 {
            let Some(s) = map.sample_li(pmf, rng.next_f64(), rng.next_f64()) else {
                continue;
            };
            let (le, pdf) = map.le(pmf, s.wi);
            let (li, s_pdf) = s.li.value();
            // Off a cell border, the direction's round trip lands in the sampled cell.
            if (pdf - s_pdf).abs() > 1e-3 * s_pdf
                || (le - li).abs().max_element() > 1e-3 * li.max_element() + 1e-6
            {
                mismatched += 1;
            }
        }
        assert!(mismatched < 20, "{mismatched} samples disagree with le");
    }
}
