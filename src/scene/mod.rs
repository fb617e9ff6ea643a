//! The scene: what the YAML file describes, resolved into world-space geometry, materials,
//! lights and cameras. Loading ([`load`]) is the only place that reads scene input files;
//! everything downstream works on a [`Scene`] value.
//!
//! Conventions: right-handed, +Y up, linear Rec.709 RGB, units as written. Positions are
//! kept in f64 here; the renderer re-centres them on its camera before converting to f32
//! (see `render::geometry`), which is what keeps sets far from the origin precise.

pub(crate) mod load;
pub(crate) mod obj;
pub(crate) mod primitives;
pub mod texture;
pub(crate) mod transform;
pub(crate) mod yaml;

pub use load::{load_file, load_str};
pub use texture::{Texels, Texture, TextureError};

use crate::asset::AssetError;
use crate::error::{Culprit, FileLoc, InputError, IoError};
use glam::{DMat3, DVec3, Vec2, Vec3};
use serde::{Deserialize, Serialize};
use std::path::PathBuf;
pub(crate) use yaml::{FacadeMode, FovAxis};

/// Why a scene could not be loaded: always the input's fault (exit code 2).
#[derive(Debug, thiserror::Error)]
pub enum LoadError {
    /// The scene is wrong at a place in its file (or in a file it names).
    #[error(transparent)]
    Input(#[from] InputError),
    /// The scene file itself could not be read.
    #[error(transparent)]
    Read(IoError),
    #[error("{loc}: cannot read environment map {}: {source}", path.display())]
    EnvironmentMap {
        loc: FileLoc,
        path: PathBuf,
        #[source]
        source: exr::error::Error,
    },
    /// A material's texture or mask can't be read or decoded.
    #[error("{loc}: cannot use the texture {}: {source}", path.display())]
    Texture {
        loc: FileLoc,
        path: PathBuf,
        #[source]
        source: Box<TextureError>,
    },
    /// The Facade the scene places can't be used.
    #[error("{loc}: cannot use the Facade {}: {source}", dir.display())]
    Facade {
        loc: FileLoc,
        dir: PathBuf,
        #[source]
        source: Box<AssetError>,
    },
}

impl LoadError {
    /// A YAML file that could not be read, or read as text.
    pub(crate) fn from_yaml_read(e: crate::fsread::YamlReadError, path: &std::path::Path) -> Self {
        match e {
            crate::fsread::YamlReadError::Io(e) => {
                LoadError::Read(IoError::new(crate::error::IoOp::Read, path, e))
            }
            crate::fsread::YamlReadError::NotUtf8(e) => LoadError::Input(e),
        }
    }

    /// The input error inside, if any (its excerpt is printed under the message).
    pub(crate) fn input_error(&self) -> Option<&InputError> {
        match self {
            LoadError::Input(e) => Some(e),
            _ => None,
        }
    }
}

impl LoadError {
    pub(crate) fn culprit(&self) -> Culprit {
        Culprit::Input
    }
}

/// A Facade placed in a scene.
#[derive(Clone)]
pub struct FacadeInstance {
    pub asset: std::sync::Arc<crate::asset::FacadeAsset>,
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

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Scene {
    /// The scene file (for messages; relative paths in it were resolved against its folder).
    pub source: PathBuf,
    pub materials: Vec<Material>,
    /// Images the materials read (by index), decoded to linear values.
    pub textures: Vec<Texture>,
    pub meshes: Vec<Mesh>,
    pub cameras: Vec<Camera>,
    pub environment: Option<Environment>,
    pub sun: Option<Sun>,
    /// Not stored with the scene (the cache stores sets and foregrounds, which have none).
    #[serde(skip)]
    pub facade: Option<FacadeInstance>,
    /// Things worth telling the user that did not stop the load (skipped triangles, ...).
    pub warnings: Vec<String>,
    /// How next-event estimation picks one of the emissive triangles.
    #[serde(default)]
    pub light_sampler: LightSampler,
}

/// How next-event estimation picks one of the scene's emissive triangles (the scene
/// file's top-level `light_sampler:`). Either is unbiased; they differ in noise.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LightSampler {
    /// A light BVH ([`crate::render`]'s `light_tree`): lights in proportion to a bound of
    /// what each could send to the shading point (position, orientation, power).
    Tree,
    /// In proportion to power (luminance times area) alone, wherever the point is. The
    /// default: the tree's build is O(n log n) in emissive triangles with a large constant
    /// (9 s for the demo street's 1.3M, lamps tessellated as fine spheres, against 2 s for
    /// the rest of the scene's preparation), paid by every task that prepares the set.
    /// Sets with many separate lights ask for `tree` (the procedural city does).
    #[default]
    Power,
}

impl Scene {
    /// A digest of what the scene describes (geometry, materials, lights, Facade), not of
    /// how its file is written: comments, formatting, key order, names and cameras don't
    /// change it. What a capture of the set reads, and nothing else.
    pub(crate) fn content_hash(&self) -> crate::hash::ContentHash {
        let mut h = crate::hash::Canonical::default();
        h.tag("facade-scene-v3");
        let index = |i: Option<u32>| i.map_or(u64::MAX, |x| x as u64);
        h.u64(self.materials.len() as u64);
        for m in &self.materials {
            for c in m.albedo.to_array() {
                h.f32(c);
            }
            h.u64(m.two_sided as u64);
            h.u64(index(m.albedo_texture)).u64(index(m.opacity));
        }
        h.u64(self.textures.len() as u64);
        for t in &self.textures {
            h.u64(t.width as u64).u64(t.height as u64);
            match &t.texels {
                Texels::Rgb(v) => {
                    h.tag("rgb").u64(v.len() as u64);
                    for p in v {
                        h.f32(p.x).f32(p.y).f32(p.z);
                    }
                }
                Texels::Scalar(v) => {
                    h.tag("scalar").u64(v.len() as u64);
                    for p in v {
                        h.f32(*p);
                    }
                }
            }
        }
        h.u64(self.meshes.len() as u64);
        for m in &self.meshes {
            h.u64(m.material.map_or(u64::MAX, |x| x as u64));
            match m.emission {
                Some(e) => e.to_array().iter().fold(h.tag("emits"), |h, c| h.f32(*c)),
                None => h.tag("dark"),
            };
            h.u64(m.positions.len() as u64);
            for p in &m.positions {
                h.f64(p.x).f64(p.y).f64(p.z);
            }
            h.u64(m.triangles.len() as u64);
            for t in &m.triangles {
                h.u64(t[0] as u64).u64(t[1] as u64).u64(t[2] as u64);
            }
            h.u64(m.normals.len() as u64);
            for n in &m.normals {
                h.f32(n.x).f32(n.y).f32(n.z);
            }
            h.u64(m.uvs.len() as u64);
            for uv in &m.uvs {
                h.f32(uv.x).f32(uv.y);
            }
        }
        match &self.environment {
            None => h.tag("no-env"),
            Some(Environment::Constant(c)) => c
                .to_array()
                .iter()
                .fold(h.tag("env-constant"), |h, v| h.f32(*v)),
            Some(Environment::Map(m)) => {
                h.tag("env-map").u64(m.width as u64).u64(m.height as u64);
                for v in m.to_world.to_cols_array() {
                    h.f64(v);
                }
                for t in &m.texels {
                    h.f32(t.x).f32(t.y).f32(t.z);
                }
                &mut h
            }
        };
        match &self.sun {
            None => h.tag("no-sun"),
            Some(s) => h
                .tag("sun")
                .f64(s.direction.x)
                .f64(s.direction.y)
                .f64(s.direction.z)
                .f32(s.radiance.x)
                .f32(s.radiance.y)
                .f32(s.radiance.z)
                .f64(s.cos_half_angle),
        };
        match &self.facade {
            None => h.tag("no-facade"),
            Some(f) => h
                .tag("facade")
                .bytes(
                    serde_json::to_string(&f.asset.manifest.files)
                        .unwrap_or_default()
                        .as_bytes(),
                )
                .tag(&format!("{:?}", f.mode)),
        };
        // The sampler changes the noise of every capture, not its expectation.
        h.tag(match self.light_sampler {
            LightSampler::Tree => "light-sampler-tree",
            LightSampler::Power => "light-sampler-power",
        });
        h.finish()
    }

    /// This scene with `other`'s materials and meshes added (a foreground in a set).
    pub(crate) fn with_objects_of(&self, other: &Scene) -> Scene {
        let mut s = self.clone();
        let offset = s.materials.len() as u32;
        let textures = s.textures.len() as u32;
        s.materials.extend(other.materials.iter().map(|m| Material {
            albedo_texture: m.albedo_texture.map(|i| i + textures),
            opacity: m.opacity.map(|i| i + textures),
            ..m.clone()
        }));
        s.textures.extend(other.textures.iter().cloned());
        s.meshes.extend(other.meshes.iter().map(|m| Mesh {
            material: m.material.map(|i| i + offset),
            ..m.clone()
        }));
        s.warnings.extend(other.warnings.iter().cloned());
        s
    }

    pub(crate) fn camera(&self, name: &str) -> Option<&Camera> {
        self.cameras.iter().find(|c| c.name == name)
    }

    pub fn triangle_count(&self) -> usize {
        self.meshes.iter().map(|m| m.triangles.len()).sum()
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Material {
    pub name: String,
    /// The albedo where there is no `albedo_texture`.
    pub albedo: Vec3,
    /// Index into [`Scene::textures`] (RGB): the albedo at each texture coordinate.
    pub albedo_texture: Option<u32>,
    /// Index into [`Scene::textures`] (scalar): an opacity mask. A ray meets the surface
    /// with probability = opacity and otherwise passes through (Mitsuba's `mask`).
    pub opacity: Option<u32>,
    pub two_sided: bool,
}

/// A world-space triangle mesh. The front side of a triangle is the one its vertices wind
/// counter-clockwise around (normal = (b - a) x (c - a)).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Mesh {
    pub name: String,
    pub positions: Vec<DVec3>,
    pub triangles: Vec<[u32; 3]>,
    /// Unit shading normals per vertex (world space, on the side of the front), or none:
    /// then shading uses the geometric normal.
    pub normals: Vec<Vec3>,
    /// Texture coordinates per vertex (OBJ's convention: v grows upwards), or none.
    pub uvs: Vec<Vec2>,
    /// Index into [`Scene::materials`]; `None` reflects nothing (a pure emitter).
    pub material: Option<u32>,
    /// Radiance emitted from the front side, if the mesh is an area light.
    pub emission: Option<Vec3>,
}

/// A pinhole camera in Mitsuba's convention.
#[derive(Debug, Clone, Serialize, Deserialize)]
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

#[derive(Debug, Clone, Serialize, Deserialize)]
pub enum Environment {
    Constant(Vec3),
    Map(EnvironmentMap),
}

/// An equirectangular map in Mitsuba 3's convention: for a world direction d,
/// v = inverse(to_world) d, u = atan2(v.x, -v.z) / 2pi wrapped to [0, 1), t = acos(v.y) / pi,
/// and row 0 is t = 0 (straight up).
#[derive(Debug, Clone, Serialize, Deserialize)]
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
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Sun {
    /// Unit vector towards the sun.
    pub direction: DVec3,
    pub radiance: Vec3,
    /// Cosine of half the angular diameter.
    pub cos_half_angle: f64,
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The light sampler is part of what a scene describes: captures made with one
    /// sampler are not another's (their noise differs).
    #[test]
    fn light_sampler_changes_the_content_hash() {
        let text = "objects:\n  - shape: rectangle\n    emission: [1, 1, 1]\n";
        let power = load_str(text, std::path::Path::new("s.yaml")).unwrap();
        assert_eq!(
            power.light_sampler,
            LightSampler::Power,
            "power is the default"
        );
        let tree = Scene {
            light_sampler: LightSampler::Tree,
            ..power.clone()
        };
        assert_ne!(tree.content_hash(), power.content_hash());
        let written = load_str(
            &format!("light_sampler: tree\n{text}"),
            std::path::Path::new("s.yaml"),
        )
        .unwrap();
        assert_eq!(written.content_hash(), tree.content_hash());
    }
}
