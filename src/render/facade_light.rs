//! A Facade as a light: its triangles emit the captured radiance (bilinear in the face
//! image at the hit's UV) from their front side, towards the capture point.
//!
//! Next-event estimation samples it the way an environment map is sampled: a texel of the
//! six faces is chosen in proportion to its luminance times its solid angle as seen from
//! the capture point, the ray from the capture point through it finds the point of the
//! mesh that shows it, and the pdf is converted to area measure there. Every vertex of a
//! face mesh lies on its own ray from the capture point and faces are triangulated in
//! image space, so each direction from the capture point meets the mesh once (folded
//! rubber sheets aside) and the pdf of a point is the pdf of its direction. Sampling by
//! triangle power instead would miss a small bright light (the Cornell box's) inside a
//! large flat triangle and turn it into fireflies.
//!
//! As a [`super::lights::Light`] it is a surface light like the emissive triangles (`l`,
//! `pdf_li`, `sample_li` below, triangles named by the Facade geometry's index), with one
//! quirk the integrator keeps: its mesh is intersected separately, never occludes, and
//! camera rays see it only in `visible` mode.

use super::distribution::{Distribution1D, Distribution2D};
use super::geometry::Geometry;
use super::lights::luminance;
use crate::asset::FacadeAsset;
use crate::cubemap::Face;
use glam::{Vec2, Vec3A};

pub(crate) struct FacadeLight {
    /// Per triangle of the Facade geometry: its three UVs and its face.
    uvs: Vec<[Vec2; 3]>,
    face: Vec<u8>,
    resolution: usize,
    images: Vec<Vec<Vec3A>>,
    /// The capture point in the geometry's local frame.
    centre: Vec3A,
    /// Face frames (forward, up, right) in f32.
    frames: [(Vec3A, Vec3A, Vec3A); 6],
    faces: Distribution1D,
    texels: Vec<Distribution2D>,
}

/// A point on the Facade chosen by [`FacadeLight::sample`].
pub(crate) struct FacadePoint {
    pub prim: u32,
    pub p: Vec3A,
    pub radiance: Vec3A,
    /// Density per unit area of the mesh (without the choice of the Facade strategy).
    pub area_pdf: f32,
}

impl FacadeLight {
    pub(crate) fn build(asset: &FacadeAsset, g: &Geometry) -> Option<FacadeLight> {
        if g.triangle_count() == 0 {
            return None;
        }
        let r = asset.resolution as usize;
        let images: Vec<Vec<Vec3A>> = asset
            .radiance
            .iter()
            .map(|img| img.iter().map(|c| Vec3A::from(*c)).collect())
            .collect();
        let mut texels = Vec::with_capacity(6);
        let mut totals = Vec::with_capacity(6);
        for img in &images {
            let mut w = vec![0f64; r * r];
            for y in 0..r {
                for x in 0..r {
                    // Bilinear lookups reach a texel out: weight by the brightest neighbour.
                    let mut m = 0f32;
                    for yy in y.saturating_sub(1)..=(y + 1).min(r - 1) {
                        for xx in x.saturating_sub(1)..=(x + 1).min(r - 1) {
                            m = m.max(luminance(img[yy * r + xx]));
                        }
                    }
                    let (s, t) = (
                        2.0 * (x as f64 + 0.5) / r as f64 - 1.0,
                        1.0 - 2.0 * (y as f64 + 0.5) / r as f64,
                    );
                    let solid_angle = 4.0 / (r * r) as f64 / (1.0 + s * s + t * t).powf(1.5);
                    w[y * r + x] = m as f64 * solid_angle;
                }
            }
            let d = Distribution2D::new(&w, r, r);
            totals.push(d.total());
            texels.push(d);
        }
        if totals.iter().sum::<f64>() <= 0.0 {
            return None;
        }
        let mut uvs = Vec::with_capacity(g.triangle_count());
        let mut face = Vec::with_capacity(g.triangle_count());
        for info in &g.info {
            let m = &asset.meshes[info.mesh as usize];
            let t = m.triangles[info.triangle as usize];
            uvs.push(t.map(|v| Vec2::from_array(m.uvs[v as usize])));
            face.push(m.face.index() as u8);
        }
        let frames = Face::ALL.map(|f| {
            let (a, b, c) = f.frame();
            (
                Vec3A::from(a.as_vec3()),
                Vec3A::from(b.as_vec3()),
                Vec3A::from(c.as_vec3()),
            )
        });
        Some(FacadeLight {
            uvs,
            face,
            resolution: r,
            images,
            centre: Vec3A::from(((asset.at - g.origin) * g.scale).as_vec3()),
            frames,
            faces: Distribution1D::new(totals),
            texels,
        })
    }

    /// Bilinear lookup in face `face` at `uv` (x / R, y / R, v down), clamped at the edges.
    #[inline]
    fn lookup(&self, face: u8, uv: Vec2) -> Vec3A {
        let r = self.resolution;
        let img = &self.images[face as usize];
        let x = (uv.x * r as f32 - 0.5).clamp(0.0, (r - 1) as f32);
        let y = (uv.y * r as f32 - 0.5).clamp(0.0, (r - 1) as f32);
        let (x0, y0) = (x.floor() as usize, y.floor() as usize);
        let (x1, y1) = ((x0 + 1).min(r - 1), (y0 + 1).min(r - 1));
        let (fx, fy) = (x - x0 as f32, y - y0 as f32);
        let top = img[y0 * r + x0] * (1.0 - fx) + img[y0 * r + x1] * fx;
        let bottom = img[y1 * r + x0] * (1.0 - fx) + img[y1 * r + x1] * fx;
        top * (1.0 - fy) + bottom * fy
    }

    /// Emitted radiance at barycentrics (b1, b2) of triangle `prim`.
    #[inline]
    pub(crate) fn radiance(&self, prim: u32, b1: f32, b2: f32) -> Vec3A {
        let [a, b, c] = self.uvs[prim as usize];
        self.lookup(
            self.face[prim as usize],
            a * (1.0 - b1 - b2) + b * b1 + c * b2,
        )
    }

    /// Density per unit solid angle, at the capture point, of direction `w` (unit).
    #[inline]
    fn direction_pdf(&self, w: Vec3A) -> f32 {
        let a = w.abs();
        let axis = if a.x >= a.y && a.x >= a.z {
            0
        } else if a.y >= a.z {
            1
        } else {
            2
        };
        let face = axis * 2 + (w[axis] < 0.0) as usize;
        let (f, u, r) = self.frames[face];
        let z = w.dot(f);
        let (s, t) = (w.dot(r) / z, w.dot(u) / z);
        let (x, y) = (
            ((s + 1.0) * 0.5).clamp(0.0, 1.0 - f32::EPSILON),
            ((1.0 - t) * 0.5).clamp(0.0, 1.0 - f32::EPSILON),
        );
        let p_uv = self.faces.pmf(face) * self.texels[face].pdf(x, y);
        p_uv * (1.0 + s * s + t * t).powf(1.5) / 4.0
    }

    /// A point of the Facade, found through a direction from the capture point.
    #[inline]
    pub(crate) fn sample(&self, g: &Geometry, u0: f64, u1: f64, u2: f64) -> Option<FacadePoint> {
        let (face, _, _) = self.faces.sample_discrete(u0);
        let ([x, y], _) = self.texels[face].sample(u1, u2);
        let (f, u, r) = self.frames[face];
        let w = (f + r * (2.0 * x - 1.0) + u * (1.0 - 2.0 * y)).normalize();
        let hit = g.intersect(self.centre, w, 0.0, f32::INFINITY)?;
        let area_pdf = self.area_pdf(g, hit.prim, hit.p);
        (area_pdf > 0.0).then(|| FacadePoint {
            prim: hit.prim,
            p: hit.p,
            radiance: self.radiance(hit.prim, hit.b1, hit.b2),
            area_pdf,
        })
    }

    /// SampleLi from `p`: a point found through [`Self::sample`], as a direction, with
    /// its solid-angle pdf times `pmf` (the probability of choosing the Facade).
    #[inline]
    pub(crate) fn sample_li(
        &self,
        g: &Geometry,
        pmf: f32,
        p: Vec3A,
        u: [f64; 3],
    ) -> Option<super::lights::LightLiSample<'static>> {
        let q = self.sample(g, u[0], u[1], u[2])?;
        let d = q.p - p;
        let d2 = d.length_squared();
        if d2 <= 0.0 || !d2.is_finite() {
            return None;
        }
        let dist = d2.sqrt();
        let wi = d / dist;
        let cos_light = -wi.dot(g.normal(q.prim));
        if cos_light <= 0.0 {
            return None;
        }
        Some(super::lights::LightLiSample {
            wi,
            dist,
            li: super::lights::SampledLi::Known {
                li: q.radiance,
                pdf: pmf * q.area_pdf * d2 / cos_light,
            },
        })
    }

    /// PDF_Li: the solid-angle density, times `pmf`, with which `sample_li` from `p`
    /// chooses point `q` of triangle `prim`.
    #[inline]
    pub(crate) fn pdf_li(&self, g: &Geometry, pmf: f32, p: Vec3A, prim: u32, q: Vec3A) -> f32 {
        let d = q - p;
        let d2 = d.length_squared();
        let cos_light = -(d / d2.sqrt()).dot(g.normal(prim));
        if cos_light <= 0.0 {
            return 0.0;
        }
        pmf * self.area_pdf(g, prim, q) * d2 / cos_light
    }

    /// Density per unit area with which `sample` picks point `q` of triangle `prim`.
    #[inline]
    pub(crate) fn area_pdf(&self, g: &Geometry, prim: u32, q: Vec3A) -> f32 {
        let d = q - self.centre;
        let d2 = d.length_squared();
        if d2 <= 0.0 {
            return 0.0;
        }
        let w = d / d2.sqrt();
        let cos = g.normal(prim).dot(w).abs();
        self.direction_pdf(w) * cos / d2
    }
}
