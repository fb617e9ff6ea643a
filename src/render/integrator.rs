//! Unidirectional path tracing with next-event estimation and multiple importance sampling
//! (power heuristic) over area lights, the environment, the sun and a Facade; Lambertian
//! surfaces only (textured, smooth-shaded, masked: [`super::surface`]); Russian roulette
//! from depth 5 as Mitsuba 3's `path` integrator.
//!
//! A Facade is a light, not a surface: a ray that reaches it takes its radiance and stops.
//! It never occludes (shadow rays test the foreground only): it stands for a set that has
//! been removed. In `lighting` mode camera rays pass through it.
//!
//! `max_depth` ([`MaxDepth`]) has Mitsuba's meaning: the number of path segments, so 1
//! shows only emitters seen directly, 2 adds direct lighting.
//!
//! Lights are met through one interface ([`super::lights`]): an escaped ray asks every
//! infinite light for `le`, a ray that hits a surface light from its front (an emissive
//! triangle, the Facade) asks that light for `l` and, to weigh it against light sampling,
//! `pdf_li`; next-event estimation asks `Lights::sample_li`. The loop never branches on
//! a light's kind.

use super::geometry::{Geometry, Hit, NO_INDEX, offset_ray_origin};
use super::lights::{Light, LightContext, LightDraw, LightPoint, Lights, basis};
use super::sampler::{Rng, sin_cos_turns};
use super::surface::{MaskDraw, Surfaces};
use super::traversal::PACKET;
use crate::settings::MaxDepth;
use glam::Vec3A;
use std::f32::consts::FRAC_1_PI;

/// Depth from which Russian roulette may end a path (Mitsuba's default rr_depth). As in
/// Mitsuba 3's `path`, the depth counts surfaces already scattered from, and roulette
/// applies once it reaches this: after the fifth bounce's direction is sampled.
const RR_DEPTH: u32 = 5;

pub(crate) struct SceneView<'a> {
    pub geometry: &'a Geometry,
    pub facade: Option<&'a Geometry>,
    /// Camera rays see the Facade (`visible` mode).
    pub facade_visible: bool,
    /// The light the Facade's mesh is (`lights.facade()`), looked up once: every camera
    /// ray of a `visible` Facade asks for it (7 instructions a hit less). The area light
    /// is looked up where a ray hits one instead: held here, its test joined the test of
    /// every bounce (+7 instructions a bounce on the Cornell box).
    pub facade_light: Option<&'a Light>,
    pub lights: &'a Lights,
    pub surfaces: Surfaces<'a>,
}

impl<'a> SceneView<'a> {
    pub(crate) fn new(p: &'a super::Prepared) -> Self {
        SceneView {
            geometry: &p.geometry,
            facade: p.facade.as_ref(),
            facade_visible: p
                .scene
                .facade
                .as_ref()
                .is_some_and(|f| f.mode == crate::scene::FacadeMode::Visible),
            facade_light: p.lights.facade(),
            lights: &p.lights,
            surfaces: Surfaces::new(p.scene, &p.geometry.info),
        }
    }

    /// Whether a ray drawn as `draw` meets triangle `prim` at (b1, b2).
    #[inline(always)]
    fn meets(&self, draw: MaskDraw) -> impl Fn(u32, f32, f32) -> bool + '_ {
        move |prim, b1, b2| self.surfaces.meets(prim, b1, b2, draw)
    }

    /// The closest surface along the ray that it meets (masks decided by `draw`).
    ///
    /// Branched per ray, not per candidate hit, so that each case is its own copy of the
    /// walk: in the plain one the candidate test is a constant `true` and compiles away.
    /// [`SceneView::intersect_camera`] branches the same way for the same reason.
    #[inline(always)]
    pub(crate) fn intersect(
        &self,
        origin: Vec3A,
        dir: Vec3A,
        tmin: f32,
        tmax: f32,
        from: u32,
        draw: MaskDraw,
    ) -> Option<super::geometry::Hit> {
        let g = self.geometry;
        if self.surfaces.has_masks {
            // The mask test reads the candidate's info itself.
            g.intersect_where(origin, dir, tmin, tmax, from, self.meets(draw))
        } else if self.surfaces.reads_info {
            // Each closer hit is a candidate for the one shaded, which will read its info
            // (for a texture or vertex normals): start loading it while the walk goes on.
            let prefetch = |prim: u32, _, _| {
                super::memory::prefetch(&g.info[prim as usize]);
                true
            };
            g.intersect_where(origin, dir, tmin, tmax, from, prefetch)
        } else {
            g.intersect_from(origin, dir, tmin, tmax, from)
        }
    }

    /// Calls `path(i, found)` for each of a pixel's camera rays (at most [`PACKET`], from
    /// the camera at the local origin) in order, with the closest surface it meets, as
    /// [`SceneView::intersect`] finds it, after walking them together
    /// (`Geometry::intersect_from_origin`): a pixel's camera rays are nearly one ray, and
    /// walked one by one each loaded and tested the same nodes.
    #[inline(always)]
    pub(crate) fn intersect_camera(
        &self,
        rays: &[CameraRay],
        mut path: impl FnMut(usize, Option<Hit>),
    ) {
        let g = self.geometry;
        let mut segments = [(Vec3A::ZERO, 0.0, 0.0); PACKET];
        for (s, r) in segments.iter_mut().zip(rays) {
            *s = (r.dir, r.tmin, r.tmax);
        }
        let segments = &segments[..rays.len()];
        let found = if self.surfaces.has_masks {
            g.intersect_from_origin(segments, |i, prim, b1, b2| {
                self.surfaces.meets(prim, b1, b2, rays[i].mask)
            })
        } else if self.surfaces.reads_info {
            g.intersect_from_origin(segments, |_, prim, _, _| {
                super::memory::prefetch(&g.info[prim as usize]);
                true
            })
        } else {
            g.intersect_from_origin(segments, |_, _, _, _| true)
        };
        for (i, h) in found[..rays.len()].iter().enumerate() {
            path(i, h.map(|h| g.hit(h)));
        }
    }

    /// Whether a surface the ray meets blocks it before `tmax`.
    #[inline(always)]
    fn occluded(&self, origin: Vec3A, dir: Vec3A, tmax: f32, from: u32, draw: MaskDraw) -> bool {
        let g = self.geometry;
        match self.surfaces.has_masks {
            false => g.occluded_from(origin, dir, tmax, from),
            true => g.occluded_where(origin, dir, tmax, from, self.meets(draw)),
        }
    }

    /// A new ray's mask seed: drawn only where masks exist, so the streams of other
    /// scenes stay as they were.
    #[inline(always)]
    fn mask_draw(&self, rng: &mut Rng) -> MaskDraw {
        MaskDraw::Random(if self.surfaces.has_masks {
            rng.next_u32()
        } else {
            0
        })
    }
}

/// Rays traced, per kind (each counted once when it is cast).
#[derive(Debug, Default, Clone, Copy)]
pub(crate) struct RayCounts {
    pub camera: u64,
    pub extension: u64,
    pub shadow: u64,
}

impl std::ops::AddAssign for RayCounts {
    fn add_assign(&mut self, o: Self) {
        self.camera += o.camera;
        self.extension += o.extension;
        self.shadow += o.shadow;
    }
}

/// What one camera sample found.
pub(crate) struct PathSample {
    pub radiance: Vec3A,
    /// The camera ray hit a surface (used for alpha).
    pub hit: bool,
    /// Albedo and front-facing normal at the first hit (zero on a miss).
    pub albedo: Vec3A,
    pub normal: Vec3A,
}

#[inline]
fn power_heuristic(a: f32, b: f32) -> f32 {
    let (a2, b2) = (a * a, b * b);
    if a2.is_infinite() {
        1.0
    } else if a2 + b2 > 0.0 {
        a2 / (a2 + b2)
    } else {
        0.0
    }
}

/// A direction about unit `n` with density cos / pi (solid angle), and that density.
#[inline]
fn cosine_hemisphere(n: Vec3A, u1: f32, u2: f32) -> (Vec3A, f32) {
    let r = u1.sqrt();
    let (sin_phi, cos_phi) = sin_cos_turns(u2);
    let z = (1.0 - u1).max(0.0).sqrt();
    let (t, b) = basis(n);
    // Unit to a few float roundings already (an orthonormal frame, r^2 + z^2 = 1,
    // sin^2 + cos^2 = 1 to rounding): normalising cost 1-2% of the render.
    (t * (r * cos_phi) + b * (r * sin_phi) + n * z, z * FRAC_1_PI)
}

/// The power-heuristic weight of a light sample divided by its pdf, p / (p^2 + q^2): one
/// division, and finite however small or large p is.
#[inline]
fn weight_over_pdf(p: f32, q: f32) -> f32 {
    let d = p * p + q * q;
    if d.is_finite() { p / d } else { 1.0 / p }
}

/// A surface light's radiance at `at`, which a ray from `prev_p` (shading normal
/// `prev_n`) reached from its front, and the MIS weight against the light sample that
/// could have found it (1 for camera rays, whose `bsdf_pdf` is infinite: light sampling
/// can't produce them).
#[inline(always)]
fn surface_emission(
    light: &Light,
    at: &LightPoint,
    facade: Option<&Geometry>,
    (prev_p, prev_n): (Vec3A, Vec3A),
    bsdf_pdf: f32,
) -> (Vec3A, f32) {
    let le = light.l(at);
    let w = if bsdf_pdf.is_infinite() {
        1.0
    } else {
        let ctx = LightContext {
            p: prev_p,
            n: prev_n,
            facade,
        };
        power_heuristic(bsdf_pdf, light.pdf_li(ctx, at))
    };
    (le, w)
}

/// A camera ray, with what its path drew before the ray was traced: the draws each ray
/// of the path makes at the start of its segment ([`CameraRay::draw`]).
#[derive(Clone, Copy)]
pub(crate) struct CameraRay {
    dir: Vec3A,
    tmin: f32,
    tmax: f32,
    mask: MaskDraw,
    nee: LightDraw,
}

impl CameraRay {
    /// The camera ray `dir` in [tmin, tmax] from the camera at the local origin, and the
    /// draws the path through it makes first (from `rng`, in the order every segment
    /// makes them), so that a pixel's camera rays can be traced together
    /// ([`SceneView::intersect_camera`]) before their paths go on ([`trace`]).
    #[inline(always)]
    pub(crate) fn draw(view: &SceneView, rng: &mut Rng, dir: Vec3A, tmin: f32, tmax: f32) -> Self {
        let mask = view.mask_draw(rng);
        let nee = view
            .lights
            .draw([rng.next_f64(), rng.next_f64(), rng.next_f64()]);
        CameraRay {
            dir,
            tmin,
            tmax,
            mask,
            nee,
        }
    }
}

/// The path through `camera` (drawn from `rng`), which found `camera_found`.
pub(crate) fn trace(
    view: &SceneView,
    rng: &mut Rng,
    camera: &CameraRay,
    camera_found: Option<Hit>,
    max_depth: MaxDepth,
    rays: &mut RayCounts,
) -> PathSample {
    let CameraRay {
        dir, tmin, tmax, ..
    } = *camera;
    let lights = view.lights;
    // The path ends when `depth` reaches this. A u32 can't count past u32::MAX segments
    // (it would overflow first), so that stands for unbounded: one comparison per bounce.
    let max_segments = match max_depth {
        MaxDepth::Unbounded => u32::MAX,
        MaxDepth::Segments(n) => n.get(),
    };
    let mut radiance = Vec3A::ZERO;
    let mut beta = Vec3A::ONE;
    let mut origin = Vec3A::ZERO;
    let mut dir = dir;
    let (mut tmin, mut tmax) = (tmin, tmax);
    // Solid-angle pdf of the BSDF sample that produced `dir` (infinite for camera rays:
    // they can't be generated by light sampling, so emission they find counts fully).
    let mut bsdf_pdf = f32::INFINITY;
    let mut prev_p = Vec3A::ZERO;
    // The shading normal there: with `prev_p`, the light context its NEE used.
    let mut prev_n = Vec3A::ZERO;
    // The triangle the current ray leaves from (none for camera rays).
    let mut leaving = NO_INDEX;
    let mut depth: u32 = 0;
    let mut first = PathSample {
        radiance: Vec3A::ZERO,
        hit: false,
        albedo: Vec3A::ZERO,
        normal: Vec3A::ZERO,
    };
    rays.camera += 1;

    loop {
        // Each segment adds one to `depth`, so it is 0 only for the camera ray.
        let (nee, found) = if depth == 0 {
            (camera.nee, camera_found)
        } else {
            let draw = view.mask_draw(rng);
            // The uniforms of next-event estimation at the surface this ray finds, drawn
            // before it is traced so that what they will read can load meanwhile.
            let nee = lights.draw([rng.next_f64(), rng.next_f64(), rng.next_f64()]);
            #[cfg(feature = "ray-log")]
            super::ray_log::record(false, origin, dir, tmin, tmax, leaving);
            (nee, view.intersect(origin, dir, tmin, tmax, leaving, draw))
        };
        if let Some(fg) = view.facade.filter(|_| depth > 0 || view.facade_visible) {
            let limit = found.map_or(tmax, |h| h.t);
            if let Some(fh) = fg.intersect(origin, dir, tmin, limit) {
                if depth == 0 {
                    first.hit = true;
                }
                let n = fh.normal;
                if dir.dot(n) < 0.0
                    && let Some(light) = view.facade_light
                {
                    let at = LightPoint {
                        tri: fh.prim,
                        p: fh.p,
                        b1: fh.b1,
                        b2: fh.b2,
                    };
                    let (le, w) =
                        surface_emission(light, &at, view.facade, (prev_p, prev_n), bsdf_pdf);
                    radiance += beta * le * w;
                }
                break;
            }
        }
        let Some(hit) = found else {
            for light in lights.infinite() {
                if let Some((le, pdf)) = light.le(dir) {
                    radiance += beta * le * power_heuristic(bsdf_pdf, pdf);
                }
            }
            break;
        };
        let n = hit.normal;
        let front = dir.dot(n) < 0.0;
        if front
            && hit.light != NO_INDEX
            && let Some(light) = lights.area()
        {
            let at = LightPoint {
                tri: hit.light,
                p: hit.p,
                b1: hit.b1,
                b2: hit.b2,
            };
            let (le, w) = surface_emission(light, &at, view.facade, (prev_p, prev_n), bsdf_pdf);
            radiance += beta * le * w;
        }
        let surfaces = &view.surfaces;
        let material = hit.material;
        let reflects = material != NO_INDEX && (front || surfaces.two_sided[material as usize]);
        // The geometric normal on the side the ray came from decides sidedness and
        // offsets; the shading normal (turned to that side) decides the cosines.
        let ng = if front { n } else { -n };
        if depth == 0 {
            first.hit = true;
            if material != NO_INDEX {
                first.albedo = surfaces.albedo(material, hit.prim, hit.b1, hit.b2);
            }
            first.normal = surfaces.shading_normal(material, hit.prim, hit.b1, hit.b2, ng);
        }
        depth += 1;
        if depth >= max_segments || !reflects {
            break;
        }
        let albedo = surfaces.albedo(material, hit.prim, hit.b1, hit.b2);
        let ns = surfaces.shading_normal(material, hit.prim, hit.b1, hit.b2, ng);

        // A ray leaving here starts off the surface on the side it goes to. Flat-shaded,
        // both rays go to the side of `ng`, and one offset origin serves both; a shading
        // normal may send one through the surface.
        let leave = offset_ray_origin(hit.p, hit.p_error, ng, ng);
        let leave_to = |w: Vec3A| {
            if w.dot(ng) >= 0.0 {
                leave
            } else {
                offset_ray_origin(hit.p, hit.p_error, ng, w)
            }
        };

        // Next-event estimation.
        let ctx = LightContext {
            p: hit.p,
            n: ns,
            facade: view.facade,
        };
        if let Some(ls) = lights.sample_li(ctx, nee) {
            let cos = ls.wi.dot(ns);
            if cos > 0.0 && ls.li.can_contribute() {
                let t_max = if ls.dist.is_finite() {
                    ls.dist * (1.0 - 1e-4)
                } else {
                    f32::INFINITY
                };
                rays.shadow += 1;
                let draw = view.mask_draw(rng);
                #[cfg(feature = "ray-log")]
                super::ray_log::record(true, leave_to(ls.wi), ls.wi, 0.0, t_max, hit.slot);
                if !view.occluded(leave_to(ls.wi), ls.wi, t_max, hit.slot, draw) {
                    let f_cos = albedo * (cos * FRAC_1_PI);
                    let (li, pdf) = ls.li.value();
                    radiance += beta * f_cos * li * weight_over_pdf(pdf, cos * FRAC_1_PI);
                }
            }
        }

        // Cosine-weighted hemisphere sample: f cos / pdf = albedo.
        let (wi, pdf) = cosine_hemisphere(ns, rng.next_f32(), rng.next_f32());
        bsdf_pdf = pdf;
        if bsdf_pdf <= 0.0 {
            break;
        }
        beta *= albedo;

        if depth >= RR_DEPTH {
            let q = beta.max_element().min(0.95);
            if rng.next_f32() >= q {
                break;
            }
            beta /= q;
        }
        if beta.max_element() <= 0.0 {
            break;
        }
        prev_p = hit.p;
        prev_n = ns;
        leaving = hit.slot;
        origin = leave_to(wi);
        dir = wi;
        tmin = 0.0;
        tmax = f32::INFINITY;
        rays.extension += 1;
    }
    first.radiance = radiance;
    first
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Unit directions (no normalising), in n's hemisphere, with E[cos] = 2/3 as the
    /// density cos / pi gives, about normals of every orientation.
    #[test]
    fn cosine_hemisphere_samples_are_unit_and_cosine_distributed() {
        let mut rng = Rng::for_sample(1, 1, 1, 1);
        for n in [
            Vec3A::Z,
            -Vec3A::Z,
            Vec3A::X,
            Vec3A::new(0.3, -0.5, 0.8).normalize(),
            Vec3A::new(-1e-4, 1.0, 1e-4).normalize(),
        ] {
            let count = 200_000;
            let mut mean_cos = 0f64;
            for _ in 0..count {
                let (w, pdf) = cosine_hemisphere(n, rng.next_f32(), rng.next_f32());
                assert!((w.length() - 1.0).abs() < 1e-6, "|w| = {}", w.length());
                let cos = w.dot(n);
                assert!(cos >= -1e-6 && (pdf - cos.max(0.0) * FRAC_1_PI).abs() < 1e-6);
                mean_cos += cos as f64;
            }
            mean_cos /= count as f64;
            assert!(
                (mean_cos - 2.0 / 3.0).abs() < 3e-3,
                "E[cos] {mean_cos} about {n}"
            );
        }
    }
}
