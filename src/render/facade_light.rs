//! A Facade as a light: its triangles emit the captured radiance (bilinear in the face
//! image at the hit's UV) from their front side, towards the capture point. Next-event
//! estimation picks a triangle in proportion to its emitted power, then a uniform point
//! on it, so the Facade is importance-sampled the way an environment map is.

use super::distribution::Distribution1D;
use super::geometry::Geometry;
use super::lights::luminance;
use crate::facade::asset::FacadeAsset;
use glam::{Vec2, Vec3A};

pub struct FacadeLight {
    /// Per triangle of the Facade geometry: its three UVs, face and area (local units).
    uvs: Vec<[Vec2; 3]>,
    face: Vec<u8>,
    area: Vec<f32>,
    dist: Distribution1D,
    resolution: usize,
    images: Vec<Vec<Vec3A>>,
}

impl FacadeLight {
    pub fn build(asset: &FacadeAsset, g: &Geometry) -> Option<FacadeLight> {
        if g.triangle_count() == 0 {
            return None;
        }
        let images: Vec<Vec<Vec3A>> = asset
            .radiance
            .iter()
            .map(|img| img.iter().map(|c| Vec3A::from(*c)).collect())
            .collect();
        let mut light = FacadeLight {
            uvs: Vec::with_capacity(g.triangle_count()),
            face: Vec::with_capacity(g.triangle_count()),
            area: Vec::with_capacity(g.triangle_count()),
            dist: Distribution1D::new(vec![1.0]),
            resolution: asset.resolution as usize,
            images,
        };
        let mut power = Vec::with_capacity(g.triangle_count());
        for (prim, info) in g.info.iter().enumerate() {
            let m = &asset.meshes[info.mesh as usize];
            let t = m.triangles[info.triangle as usize];
            let uv = t.map(|v| Vec2::from_array(m.uvs[v as usize]));
            let face = m.face.index() as u8;
            let [a, b, c] = g.vertices(prim as u32);
            let area = 0.5 * (b - a).cross(c - a).length();
            light.uvs.push(uv);
            light.face.push(face);
            light.area.push(area);
            // Mean radiance from a few points of the triangle; a small floor keeps the pdf
            // positive wherever the texture may be bright between them.
            let probe = [uv[0], uv[1], uv[2], (uv[0] + uv[1] + uv[2]) / 3.0];
            let mean = probe
                .iter()
                .map(|p| luminance(light.lookup(face, *p)) as f64)
                .sum::<f64>()
                / 4.0;
            power.push(area as f64 * (mean + 1e-6));
        }
        let total: f64 = power.iter().sum();
        if !(total > 0.0) {
            return None;
        }
        light.dist = Distribution1D::new(power);
        Some(light)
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
    pub fn radiance(&self, prim: u32, b1: f32, b2: f32) -> Vec3A {
        let [a, b, c] = self.uvs[prim as usize];
        self.lookup(
            self.face[prim as usize],
            a * (1.0 - b1 - b2) + b * b1 + c * b2,
        )
    }

    /// A point on the Facade: (triangle, barycentrics, area pdf without the strategy
    /// choice).
    #[inline]
    pub fn sample(&self, u0: f32, u1: f32, u2: f32) -> (u32, f32, f32, f32) {
        let (k, pmf, _) = self.dist.sample_discrete(u0);
        let su = u1.sqrt();
        let (b1, b2) = (u2 * su, 1.0 - su);
        // (b0 = 1 - b1 - b2 = su - u2 su >= 0.)
        (k as u32, b1, b2, pmf / self.area[k])
    }

    /// Area pdf of choosing a point on triangle `prim` (without the strategy choice).
    #[inline]
    pub fn area_pdf(&self, prim: u32) -> f32 {
        self.dist.pmf(prim as usize) / self.area[prim as usize]
    }
}
