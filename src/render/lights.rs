//! Light sources for next-event estimation: emissive triangles (chosen in proportion to
//! their power), the environment (constant, or a lat-long map importance-sampled by
//! luminance) and the sun (a cone of directions). Each strategy is picked with equal
//! probability; every pdf here is per unit solid angle and includes that choice.

use super::distribution::{Distribution1D, Distribution2D};
use super::geometry::{Geometry, NO_INDEX};
use super::sampler::sin_cos_turns;
use crate::scene::{Environment, Scene};
use glam::{Mat3A, Vec3, Vec3A};
use std::f32::consts::PI;

pub struct AreaLights {
    /// By light index, what sampling and evaluating a light reads, in one place.
    tris: Vec<LightTriangle>,
    dist: Distribution1D,
}

struct LightTriangle {
    vertices: [Vec3A; 3],
    normal: Vec3A,
    emission: Vec3A,
    /// Probability per unit area of a point on this light: pmf / area.
    density: f32,
}

pub enum EnvLight {
    Constant(Vec3A),
    Map(EnvMapLight),
}

pub struct EnvMapLight {
    width: usize,
    height: usize,
    texels: Vec<Vec3A>,
    to_world: Mat3A,
    to_local: Mat3A,
    dist: Distribution2D,
}

pub struct SunLight {
    dir: Vec3A,
    radiance: Vec3A,
    cos_max: f32,
    /// 1 - cos_max, computed without cancellation (the real sun's is ~1e-5).
    one_minus_cos_max: f32,
    tangent: Vec3A,
    bitangent: Vec3A,
}

pub struct Lights {
    pub area: Option<AreaLights>,
    pub facade: Option<super::facade_light::FacadeLight>,
    pub env: Option<EnvLight>,
    pub sun: Option<SunLight>,
    strategies: u32,
    select_pdf: f32,
}

/// A sampled light direction as seen from a shading point.
#[derive(Debug, Clone, Copy)]
pub(crate) struct LightSample {
    pub wi: Vec3A,
    /// Distance to the sampled point; infinite for distant lights.
    pub dist: f32,
    pub li: Vec3A,
    pub pdf: f32,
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
        let area = {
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
                let power = emission
                    .iter()
                    .zip(&area)
                    .map(|(e, a)| (luminance(*e) as f64).max(1e-30) * *a as f64)
                    .collect();
                let dist = Distribution1D::new(power);
                let tris = prims
                    .iter()
                    .enumerate()
                    .map(|(k, &prim)| LightTriangle {
                        vertices: geometry.vertices(prim),
                        normal: geometry.info[prim as usize].normal,
                        emission: emission[k],
                        density: dist.pmf(k) / area[k],
                    })
                    .collect();
                AreaLights { tris, dist }
            })
        };
        let env = scene.environment.as_ref().and_then(|e| match e {
            Environment::Constant(c) => {
                (c.max_element() > 0.0).then(|| EnvLight::Constant(Vec3A::from(*c)))
            }
            Environment::Map(m) => {
                let texels: Vec<Vec3A> = m.texels.iter().map(|t| Vec3A::from(*t)).collect();
                let (w, h) = (m.width, m.height);
                // Weight each texel by the brightest of its 3x3 neighbourhood: bilinear
                // lookups reach one texel out, and the pdf must be positive wherever the
                // radiance is.
                let mut weights = vec![0f64; w * h];
                for y in 0..h {
                    let sin_theta = ((y as f64 + 0.5) / h as f64 * std::f64::consts::PI).sin();
                    for x in 0..w {
                        let mut m = 0f32;
                        for dy in -1i64..=1 {
                            let yy = (y as i64 + dy).clamp(0, h as i64 - 1) as usize;
                            for dx in -1i64..=1 {
                                let xx = (x as i64 + dx).rem_euclid(w as i64) as usize;
                                m = m.max(luminance(texels[yy * w + xx]));
                            }
                        }
                        weights[y * w + x] = m as f64 * sin_theta;
                    }
                }
                let dist = Distribution2D::new(&weights, w, h);
                if dist.total() <= 0.0 {
                    return None;
                }
                let to_world = Mat3A::from(m.to_world.as_mat3());
                Some(EnvLight::Map(EnvMapLight {
                    width: w,
                    height: h,
                    texels,
                    to_world,
                    to_local: to_world.transpose(),
                    dist,
                }))
            }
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
            (Some(f), Some(g)) => super::facade_light::FacadeLight::build(&f.asset, g),
            _ => None,
        };
        let strategies = area.is_some() as u32
            + env.is_some() as u32
            + sun.is_some() as u32
            + facade_light.is_some() as u32;
        Lights {
            area,
            facade: facade_light,
            env,
            sun,
            strategies,
            select_pdf: if strategies > 0 {
                1.0 / strategies as f32
            } else {
                0.0
            },
        }
    }

    pub(crate) fn is_empty(&self) -> bool {
        self.strategies == 0
    }

    /// Samples a light as seen from `p` with three uniforms. `facade` is the Facade's
    /// geometry when the scene has one.
    #[inline]
    pub(crate) fn sample(&self, facade: Option<&Geometry>, p: Vec3A, u: [f32; 3]) -> Option<LightSample> {
        if self.strategies == 0 {
            return None;
        }
        let scaled = u[0] * self.strategies as f32;
        let mut k = (scaled as u32).min(self.strategies - 1);
        let u_rest = (scaled - k as f32).min(1.0 - f32::EPSILON);
        if let Some(a) = &self.area {
            if k == 0 {
                return self.sample_area(a, p, u_rest, u[1], u[2]);
            }
            k -= 1;
        }
        if let Some(e) = &self.env {
            if k == 0 {
                return self.sample_env(e, u[1], u[2]);
            }
            k -= 1;
        }
        if let Some(s) = &self.sun
            && k == 0
        {
            return Some(self.sample_sun(s, u[1], u[2]));
        }
        let (f, g) = (self.facade.as_ref()?, facade?);
        let q = f.sample(g, u_rest, u[1], u[2])?;
        let d = q.p - p;
        let d2 = d.length_squared();
        if d2 <= 0.0 || !d2.is_finite() {
            return None;
        }
        let dist = d2.sqrt();
        let wi = d / dist;
        let cos_light = -wi.dot(g.info[q.prim as usize].normal);
        if cos_light <= 0.0 {
            return None;
        }
        Some(LightSample {
            wi,
            dist,
            li: q.radiance,
            pdf: self.select_pdf * q.area_pdf * d2 / cos_light,
        })
    }

    /// Solid-angle pdf with which `sample` would have chosen the point `q` on Facade
    /// triangle `prim`, seen from `p`.
    #[inline]
    pub(crate) fn facade_pdf(&self, g: &Geometry, prim: u32, p: Vec3A, q: Vec3A) -> f32 {
        let Some(f) = &self.facade else { return 0.0 };
        let d = q - p;
        let d2 = d.length_squared();
        let cos_light = -(d / d2.sqrt()).dot(g.info[prim as usize].normal);
        if cos_light <= 0.0 {
            return 0.0;
        }
        self.select_pdf * f.area_pdf(g, prim, q) * d2 / cos_light
    }

    #[inline]
    fn sample_area(
        &self,
        a: &AreaLights,
        p: Vec3A,
        u0: f32,
        u1: f32,
        u2: f32,
    ) -> Option<LightSample> {
        let (k, _, _) = a.dist.sample_discrete(u0);
        let light = &a.tris[k];
        let [v0, v1, v2] = light.vertices;
        let su = u1.sqrt();
        let (b0, b1) = (1.0 - su, u2 * su);
        let q = v0 * b0 + v1 * b1 + v2 * (1.0 - b0 - b1);
        let d = q - p;
        let d2 = d.length_squared();
        if d2 <= 0.0 || !d2.is_finite() {
            return None;
        }
        let dist = d2.sqrt();
        let wi = d / dist;
        let cos_light = -wi.dot(light.normal);
        if cos_light <= 0.0 {
            return None;
        }
        let pdf = self.select_pdf * light.density * d2 / cos_light;
        Some(LightSample {
            wi,
            dist,
            li: light.emission,
            pdf,
        })
    }

    fn sample_env(&self, e: &EnvLight, u1: f32, u2: f32) -> Option<LightSample> {
        match e {
            EnvLight::Constant(c) => {
                let z = 1.0 - 2.0 * u1;
                let r = (1.0 - z * z).max(0.0).sqrt();
                let (sin_phi, cos_phi) = sin_cos_turns(u2);
                let wi = Vec3A::new(r * cos_phi, r * sin_phi, z);
                Some(LightSample {
                    wi,
                    dist: f32::INFINITY,
                    li: *c,
                    pdf: self.select_pdf / (4.0 * PI),
                })
            }
            EnvLight::Map(m) => {
                let ([u, v], pdf_uv) = m.dist.sample(u1, u2);
                let theta = v * PI;
                let sin_theta = theta.sin();
                if pdf_uv <= 0.0 || sin_theta <= 0.0 {
                    return None;
                }
                let phi = u * 2.0 * PI;
                let local = Vec3A::new(sin_theta * phi.sin(), theta.cos(), -sin_theta * phi.cos());
                let wi = (m.to_world * local).normalize();
                let pdf = self.select_pdf * pdf_uv / (2.0 * PI * PI * sin_theta);
                Some(LightSample {
                    wi,
                    dist: f32::INFINITY,
                    li: m.lookup(u, v),
                    pdf,
                })
            }
        }
    }

    fn sample_sun(&self, s: &SunLight, u1: f32, u2: f32) -> LightSample {
        let one_minus_cos = u1 * s.one_minus_cos_max;
        let cos_theta = 1.0 - one_minus_cos;
        let sin_theta = (one_minus_cos * (2.0 - one_minus_cos)).max(0.0).sqrt();
        let (sin_phi, cos_phi) = sin_cos_turns(u2);
        let wi = (s.dir * cos_theta + (s.tangent * cos_phi + s.bitangent * sin_phi) * sin_theta)
            .normalize();
        LightSample {
            wi,
            dist: f32::INFINITY,
            li: s.radiance,
            pdf: self.select_pdf * s.pdf(),
        }
    }

    /// Solid-angle pdf with which `sample` would have chosen the point `q` on area-light
    /// triangle `light` (its index in the light list), seen from `p`.
    #[inline]
    pub(crate) fn area_pdf(&self, light: u32, p: Vec3A, q: Vec3A) -> f32 {
        let Some(a) = &self.area else { return 0.0 };
        let k = light as usize;
        let d = q - p;
        let d2 = d.length_squared();
        let light = &a.tris[k];
        let cos_light = -(d / d2.sqrt()).dot(light.normal);
        if cos_light <= 0.0 {
            return 0.0;
        }
        self.select_pdf * light.density * d2 / cos_light
    }

    /// Emitted radiance of light `light` (index in the light list).
    #[inline]
    pub(crate) fn area_emission(&self, light: u32) -> Vec3A {
        self.area
            .as_ref()
            .map_or(Vec3A::ZERO, |a| a.tris[light as usize].emission)
    }

    /// Radiance of the environment in direction `d`, and the pdf of sampling it.
    #[inline]
    pub(crate) fn env(&self, d: Vec3A) -> Option<(Vec3A, f32)> {
        match self.env.as_ref()? {
            EnvLight::Constant(c) => Some((*c, self.select_pdf / (4.0 * PI))),
            EnvLight::Map(m) => {
                let local = m.to_local * d;
                let u = (local.x.atan2(-local.z) / (2.0 * PI)).rem_euclid(1.0);
                let v = local.y.clamp(-1.0, 1.0).acos() / PI;
                let sin_theta = (1.0 - local.y * local.y).max(0.0).sqrt();
                let pdf = if sin_theta > 0.0 {
                    self.select_pdf
                        * m.dist
                            .pdf(u.min(1.0 - f32::EPSILON), v.min(1.0 - f32::EPSILON))
                        / (2.0 * PI * PI * sin_theta)
                } else {
                    0.0
                };
                Some((m.lookup(u, v), pdf))
            }
        }
    }

    /// Radiance of the sun in direction `d` (zero outside its disk), and the pdf.
    #[inline]
    pub(crate) fn sun(&self, d: Vec3A) -> Option<(Vec3A, f32)> {
        let s = self.sun.as_ref()?;
        (d.dot(s.dir) >= s.cos_max).then(|| (s.radiance, self.select_pdf * s.pdf()))
    }
}

impl SunLight {
    #[inline]
    fn pdf(&self) -> f32 {
        1.0 / (2.0 * PI * self.one_minus_cos_max)
    }
}

impl EnvMapLight {
    /// Bilinear lookup at (u, v) in [0,1]^2; texel centres at half-integers, u wraps.
    #[inline]
    fn lookup(&self, u: f32, v: f32) -> Vec3A {
        let (w, h) = (self.width as i64, self.height as i64);
        let x = u * w as f32 - 0.5;
        let y = v * h as f32 - 0.5;
        let (x0, y0) = (x.floor(), y.floor());
        let (fx, fy) = (x - x0, y - y0);
        let xi = |i: i64| i.rem_euclid(w) as usize;
        let yi = |j: i64| j.clamp(0, h - 1) as usize;
        let (x0, y0) = (x0 as i64, y0 as i64);
        let t = |xx: usize, yy: usize| self.texels[yy * self.width + xx];
        let top = t(xi(x0), yi(y0)) * (1.0 - fx) + t(xi(x0 + 1), yi(y0)) * fx;
        let bottom = t(xi(x0), yi(y0 + 1)) * (1.0 - fx) + t(xi(x0 + 1), yi(y0 + 1)) * fx;
        top * (1.0 - fy) + bottom * fy
    }
}
