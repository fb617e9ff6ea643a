//! The scene: what the YAML file describes, resolved into world-space geometry, materials,
//! lights and cameras. Loading ([`load`]) is the only place that reads scene input files;
//! everything downstream works on a [`Scene`] value.
//!
//! Conventions: right-handed, +Y up, linear Rec.709 RGB, units as written. Positions are
//! kept in f64 here; the renderer re-centres them on its camera before converting to f32
//! (see `render::geometry`), which is what keeps sets far from the origin precise.

pub mod load;
pub mod obj;
pub mod primitives;
pub mod transform;
pub mod yaml;

pub use load::{load_file, load_str};

use glam::{DMat3, DVec3, Vec3};
use std::path::PathBuf;
pub use yaml::{FacadeMode, FovAxis};

/// A Facade placed in a scene.
#[derive(Clone)]
pub struct FacadeInstance {
    pub asset: std::sync::Arc<crate::facade::asset::FacadeAsset>,
    pub mode: FacadeMode,
}

impl std::fmt::Debug for FacadeInstance {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "FacadeInstance({}, {:?})",
            self.asset.dir.display(),
            self.mode
        )
    }
}

#[derive(Debug, Clone)]
pub struct Scene {
    /// The scene file (for messages; relative paths in it were resolved against its folder).
    pub source: PathBuf,
    pub materials: Vec<Material>,
    pub meshes: Vec<Mesh>,
    pub cameras: Vec<Camera>,
    pub environment: Option<Environment>,
    pub sun: Option<Sun>,
    pub facade: Option<FacadeInstance>,
    /// Things worth telling the user that did not stop the load (skipped triangles, ...).
    pub warnings: Vec<String>,
}

impl Scene {
    pub fn camera(&self, name: &str) -> Option<&Camera> {
        self.cameras.iter().find(|c| c.name == name)
    }

    pub fn triangle_count(&self) -> usize {
        self.meshes.iter().map(|m| m.triangles.len()).sum()
    }
}

#[derive(Debug, Clone, PartialEq)]
pub struct Material {
    pub name: String,
    pub albedo: Vec3,
    pub two_sided: bool,
}

/// A world-space triangle mesh. The front side of a triangle is the one its vertices wind
/// counter-clockwise around (normal = (b - a) x (c - a)).
#[derive(Debug, Clone)]
pub struct Mesh {
    pub name: String,
    pub positions: Vec<DVec3>,
    pub triangles: Vec<[u32; 3]>,
    /// Index into [`Scene::materials`]; `None` reflects nothing (a pure emitter).
    pub material: Option<u32>,
    /// Radiance emitted from the front side, if the mesh is an area light.
    pub emission: Option<Vec3>,
}

/// A pinhole camera in Mitsuba's convention.
#[derive(Debug, Clone)]
pub struct Camera {
    pub name: String,
    pub position: DVec3,
    /// Unit vectors of the camera frame. Image x grows towards `-left` (to the right),
    /// image y grows towards `-up` (row 0 is the top).
    pub left: DVec3,
    pub up: DVec3,
    pub forward: DVec3,
    pub fov_degrees: f64,
    pub fov_axis: FovAxis,
    pub width: u32,
    pub height: u32,
    pub near: f64,
    pub far: f64,
}

#[derive(Debug, Clone)]
pub enum Environment {
    Constant(Vec3),
    Map(EnvironmentMap),
}

/// An equirectangular map in Mitsuba 3's convention: for a world direction d,
/// v = inverse(to_world) d, u = atan2(v.x, -v.z) / 2pi wrapped to [0, 1), t = acos(v.y) / pi,
/// and row 0 is t = 0 (straight up).
#[derive(Debug, Clone)]
pub struct EnvironmentMap {
    pub path: PathBuf,
    pub width: usize,
    pub height: usize,
    /// Row-major texels, already multiplied by the scale.
    pub texels: Vec<Vec3>,
    /// Rotation from map space to world space.
    pub to_world: DMat3,
}

/// A distant disk light.
#[derive(Debug, Clone)]
pub struct Sun {
    /// Unit vector towards the sun.
    pub direction: DVec3,
    pub radiance: Vec3,
    /// Cosine of half the angular diameter.
    pub cos_half_angle: f64,
}
