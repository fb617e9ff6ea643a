//! What a ray finds where it hits a triangle, beyond the triangle itself: the shading
//! normal (the mesh's vertex normals interpolated), the albedo (the material's colour or
//! its texture at the interpolated texture coordinate), and whether a masked surface is
//! there at all for this ray.
//!
//! Masks follow Mitsuba's `mask` BSDF: a ray meets the surface with probability equal to
//! the opacity and otherwise goes on unchanged. Here that is decided inside the BVH
//! traversal, for camera, extension and shadow rays alike, so a ray passing a leaf's
//! transparent part needs no new ray (and no offset). The decision is a hash of a
//! per-ray seed (drawn from the sample's stream, only in scenes that have masks) and the
//! triangle, so it is deterministic whatever the tiling or threads, independent between
//! the surfaces a ray crosses, and exact at opacity 0 and 1. The geometric normal still
//! decides sidedness and ray offsets; the shading normal is turned to its side.

use super::geometry::{NO_INDEX, PrimInfo};
use super::sampler::unit_hash;
use crate::scene::{Mesh, Scene, Texture};
use glam::{Vec2, Vec3A};

/// How a masked surface is decided for one ray.
#[derive(Debug, Clone, Copy)]
pub(crate) enum MaskDraw {
    /// Met with probability = opacity, from this ray's seed.
    Random(u32),
    /// Met where the opacity is over one half (the deterministic depth ray).
    Threshold,
}

pub(crate) struct Surfaces<'a> {
    meshes: &'a [Mesh],
    /// The geometry's per-triangle info, read only where a texture or vertex normals need
    /// the triangle's corners: a hit brings its normal, material and light with it
    /// (`Hit`), and a triangle's info is a miss. Indexed here, not passed as a reference,
    /// so that the compiler cannot load it before it knows it is needed.
    info: &'a [PrimInfo],
    textures: &'a [Texture],
    /// Per material: its colour, its albedo texture and mask (NO_INDEX for none).
    albedo: Vec<Vec3A>,
    albedo_texture: Vec<u32>,
    opacity: Vec<u32>,
    /// Per material: no mesh of it has vertex normals, so its shading normal is the
    /// geometric one without reading the triangle's corners.
    flat: Vec<bool>,
    pub two_sided: Vec<bool>,
    /// Some material has a mask: rays draw a mask seed (otherwise they don't, so the
    /// random streams of unmasked scenes are what they always were).
    pub has_masks: bool,
    /// Shading reads some triangles' info (for a texture, or vertex normals): then it is
    /// worth loading at each candidate hit, while the walk goes on.
    pub reads_info: bool,
}

impl<'a> Surfaces<'a> {
    pub(crate) fn new(scene: &'a Scene, info: &'a [PrimInfo]) -> Self {
        let m = &scene.materials;
        let index = |i: Option<u32>| i.unwrap_or(NO_INDEX);
        let mut flat = vec![true; m.len()];
        for mesh in scene.meshes.iter().filter(|mesh| !mesh.normals.is_empty()) {
            if let Some(i) = mesh.material {
                flat[i as usize] = false;
            }
        }
        let reads_info = m.iter().any(|m| m.albedo_texture.is_some())
            || scene.meshes.iter().any(|m| !m.normals.is_empty());
        Surfaces {
            meshes: &scene.meshes,
            info,
            textures: &scene.textures,
            albedo: m.iter().map(|m| Vec3A::from(m.albedo)).collect(),
            albedo_texture: m.iter().map(|m| index(m.albedo_texture)).collect(),
            opacity: m.iter().map(|m| index(m.opacity)).collect(),
            flat,
            two_sided: m.iter().map(|m| m.two_sided).collect(),
            has_masks: m.iter().any(|m| m.opacity.is_some()),
            reads_info,
        }
    }

    #[inline]
    fn corners(&self, prim: u32) -> (&Mesh, [u32; 3]) {
        let info = &self.info[prim as usize];
        let mesh = &self.meshes[info.mesh as usize];
        (mesh, mesh.triangles[info.triangle as usize])
    }

    #[inline]
    fn uv(&self, prim: u32, b1: f32, b2: f32) -> Vec2 {
        let (mesh, [a, b, c]) = self.corners(prim);
        let uv = |i: u32| mesh.uvs[i as usize];
        uv(a) * (1.0 - b1 - b2) + uv(b) * b1 + uv(c) * b2
    }

    /// The albedo of `material` (not NO_INDEX), triangle `prim`'s, at (b1, b2).
    #[inline]
    pub(crate) fn albedo(&self, material: u32, prim: u32, b1: f32, b2: f32) -> Vec3A {
        let m = material as usize;
        match self.albedo_texture[m] {
            NO_INDEX => self.albedo[m],
            t => Vec3A::from(self.textures[t as usize].rgb(self.uv(prim, b1, b2))),
        }
    }

    /// The shading normal at (b1, b2) of triangle `prim`, whose material is `material`, on
    /// the side of `facing` (the geometric normal turned towards the incoming ray):
    /// `facing` itself where the mesh has no normals (known from the material alone when
    /// none of its meshes has any).
    #[inline]
    pub(crate) fn shading_normal(
        &self,
        material: u32,
        prim: u32,
        b1: f32,
        b2: f32,
        facing: Vec3A,
    ) -> Vec3A {
        if material != NO_INDEX && self.flat[material as usize] {
            return facing;
        }
        let (mesh, [a, b, c]) = self.corners(prim);
        if mesh.normals.is_empty() {
            return facing;
        }
        let n = |i: u32| Vec3A::from(mesh.normals[i as usize]);
        let ns = (n(a) * (1.0 - b1 - b2) + n(b) * b1 + n(c) * b2).normalize_or_zero();
        if ns == Vec3A::ZERO {
            // Opposite normals at the corners cancel: nothing to interpolate.
            facing
        } else if ns.dot(facing) < 0.0 {
            -ns
        } else {
            ns
        }
    }

    /// Whether a ray drawn as `draw` meets triangle `prim` at (b1, b2): always, unless its
    /// material has a mask.
    #[inline]
    pub(crate) fn meets(&self, prim: u32, b1: f32, b2: f32, draw: MaskDraw) -> bool {
        let material = self.info[prim as usize].material;
        if material == NO_INDEX {
            return true;
        }
        match self.opacity[material as usize] {
            NO_INDEX => true,
            t => {
                let opacity = self.textures[t as usize].value(self.uv(prim, b1, b2));
                let u = match draw {
                    MaskDraw::Random(seed) => unit_hash(seed as u64, prim as u64),
                    MaskDraw::Threshold => 0.5,
                };
                // 0 <= u < 1: opacity 1 is always met, 0 never.
                u < opacity
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::{DVec3, Vec3};

    fn triangle_with_normals(normals: Vec<Vec3>) -> Scene {
        Scene {
            source: "test".into(),
            materials: vec![],
            textures: vec![],
            meshes: vec![Mesh {
                name: "m".into(),
                positions: vec![DVec3::ZERO, DVec3::X, DVec3::Y],
                triangles: vec![[0, 1, 2]],
                normals,
                uvs: vec![],
                material: None,
                emission: None,
            }],
            cameras: vec![],
            environment: None,
            sun: None,
            facade: None,
            warnings: vec![],
            light_sampler: Default::default(),
        }
    }

    const INFO: PrimInfo = PrimInfo {
        material: NO_INDEX,
        light: NO_INDEX,
        mesh: 0,
        triangle: 0,
    };

    /// Barycentric interpolation of the corners' normals, normalised, on the side of the
    /// geometric normal the ray came from; flat where there are none.
    #[test]
    fn shading_normals_interpolate_the_corners_on_the_facing_side() {
        let tilt = |x: f32| Vec3::new(x, 0.0, 1.0).normalize();
        let scene = triangle_with_normals(vec![tilt(-1.0), tilt(1.0), tilt(1.0)]);
        let s = Surfaces::new(&scene, &[INFO]);
        // At the first corner: its own normal.
        let n = s.shading_normal(NO_INDEX, 0, 0.0, 0.0, Vec3A::Z);
        assert!((n - Vec3A::from(tilt(-1.0))).length() < 1e-6);
        // Half-way between the first corner and the other two: straight up.
        let n = s.shading_normal(NO_INDEX, 0, 0.25, 0.25, Vec3A::Z);
        assert!((n - Vec3A::Z).length() < 1e-6, "{n}");
        // A quarter of the way: (-0.75 + 0.25) / sqrt(2) = -1/(2 sqrt 2) in x.
        let n = s.shading_normal(NO_INDEX, 0, 0.125, 0.125, Vec3A::Z);
        let want = Vec3A::new(-0.5, 0.0, 1.0).normalize();
        assert!((n - want).length() < 1e-6, "{n} vs {want}");
        // Seen from the back: the same normal, turned to the back.
        let n = s.shading_normal(NO_INDEX, 0, 0.125, 0.125, -Vec3A::Z);
        assert!((n + want).length() < 1e-6, "{n}");
        // No normals: the facing geometric normal itself.
        let flat = triangle_with_normals(vec![]);
        let s = Surfaces::new(&flat, &[INFO]);
        assert_eq!(
            s.shading_normal(NO_INDEX, 0, 0.3, 0.3, -Vec3A::Z),
            -Vec3A::Z
        );
    }

    /// A material none of whose meshes has vertex normals shades with the geometric normal
    /// without reading the triangle's info; one that has a mesh with normals reads them,
    /// and then the scene's shading reads info (so hits prefetch it).
    #[test]
    fn materials_without_vertex_normals_shade_flat_without_the_info() {
        let tilt = Vec3::new(1.0, 0.0, 1.0).normalize();
        let mut scene = triangle_with_normals(vec![tilt; 3]);
        let mut flat_mesh = scene.meshes[0].clone();
        flat_mesh.normals.clear();
        flat_mesh.material = Some(1);
        scene.meshes[0].material = Some(0);
        scene.meshes.push(flat_mesh);
        scene.materials = (0..2)
            .map(|i| crate::scene::Material {
                name: format!("m{i}"),
                albedo: Vec3::splat(0.5),
                albedo_texture: None,
                opacity: None,
                two_sided: false,
            })
            .collect();
        let info = [0, 1].map(|mesh| PrimInfo {
            material: mesh,
            mesh,
            ..INFO
        });
        let s = Surfaces::new(&scene, &info);
        assert!(s.reads_info);
        let n = s.shading_normal(0, 0, 0.2, 0.2, Vec3A::Z);
        assert!((n - Vec3A::from(tilt)).length() < 1e-6, "{n}");
        assert_eq!(s.shading_normal(1, 1, 0.2, 0.2, -Vec3A::Z), -Vec3A::Z);
        // The flat material never reads its info: a triangle index past the info's end
        // would panic if it did.
        assert_eq!(s.shading_normal(1, 99, 0.2, 0.2, Vec3A::Z), Vec3A::Z);
        // Without the smooth mesh nothing reads info.
        scene.meshes.remove(0);
        assert!(!Surfaces::new(&scene, &info).reads_info);
    }

    /// Unmasked surfaces are always met; the hash decision is uniform and independent
    /// of the triangle.
    #[test]
    fn mask_decisions_are_uniform_per_ray_and_triangle() {
        let scene = triangle_with_normals(vec![]);
        let s = Surfaces::new(&scene, &[INFO]);
        assert!(!s.has_masks);
        assert!(s.meets(0, 0.2, 0.2, MaskDraw::Random(7)));
        let n = 100_000u32;
        let below = |prim: u32| {
            (0..n)
                .filter(|&seed| unit_hash(seed as u64, prim as u64) < 0.3)
                .count() as f64
                / n as f64
        };
        assert!((below(0) - 0.3).abs() < 0.005 && (below(12345) - 0.3).abs() < 0.005);
        // Two triangles crossed by one ray decide independently: P(both) = 0.3^2.
        let both = (0..n)
            .filter(|&seed| unit_hash(seed as u64, 1) < 0.3 && unit_hash(seed as u64, 2) < 0.3)
            .count() as f64
            / n as f64;
        assert!((both - 0.09).abs() < 0.004, "{both}");
    }
}
