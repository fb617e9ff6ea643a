//! Scene file -> [`Scene`]: parse, resolve paths and transforms, load OBJ and EXR inputs,
//! and check everything a render needs, reporting `file:line:column` for each problem.

use super::LoadError;
use super::yaml::{
    self, CameraSpec, EnvironmentSpec, NormalsSpec, ObjectSpec, SceneFile, ShapeKind, SunSpec,
};
use super::{
    Camera, Environment, EnvironmentMap, Material, Mesh, Scene, Sun, Texture, primitives, texture,
    transform,
};
use crate::error::{FileLoc, InputError, from_yaml_error};
use glam::{DMat3, DMat4, DVec3, Vec3};
use serde_saphyr::{Location, Spanned};
use std::path::{Path, PathBuf};

/// Largest sphere subdivision level accepted: 20 * 4^10 = 21M triangles.
const MAX_SPHERE_SUBDIVISIONS: u32 = 10;

type Result<T, E = LoadError> = std::result::Result<T, E>;

pub fn load_file(path: &Path) -> Result<Scene> {
    let text = crate::fsread::read_yaml(path, crate::settings::limits::get().yaml_bytes)
        .map_err(|e| LoadError::from_yaml_read(e, path))?;
    load_str(&text, path)
}

/// Loads a scene from its text; `path` names it in messages and anchors relative paths.
pub fn load_str(text: &str, path: &Path) -> Result<Scene> {
    let file: SceneFile =
        serde_saphyr::from_str_with_options(text, crate::settings::limits::yaml_options())
            .map_err(|e| from_yaml_error(path, text, &e))?;
    resolve_file(file, path)
}

/// Resolves an already parsed scene (or a fragment of one embedded in another file,
/// such as a shot's foreground): `path` is the file its locations refer to.
pub(crate) fn resolve_file(file: SceneFile, path: &Path) -> Result<Scene> {
    Resolver {
        path,
        dir: path.parent().unwrap_or(Path::new(".")).to_path_buf(),
    }
    .resolve(file)
}

struct Resolver<'a> {
    path: &'a Path,
    dir: PathBuf,
}

fn vec3(v: &yaml::Vec3Spec) -> DVec3 {
    DVec3::new(v[0].0, v[1].0, v[2].0)
}

fn rgb(v: &yaml::Rgb) -> Vec3 {
    Vec3::new(v.0[0] as f32, v.0[1] as f32, v.0[2] as f32)
}

impl Resolver<'_> {
    fn loc(&self, l: &Location) -> FileLoc {
        FileLoc::new(self.path, l.line(), l.column())
    }

    fn err<T>(&self, l: &Location, message: impl Into<String>) -> Result<T> {
        Err(InputError::new(self.loc(l), message).into())
    }

    fn resolve(&self, file: SceneFile) -> Result<Scene> {
        let mut warnings = Vec::new();
        let (materials, textures) = self.materials(&file)?;
        let mut meshes = Vec::new();
        let mut skipped = 0usize;
        let (mut triangles, max_triangles) = (0u64, crate::settings::limits::get().triangles);
        for (i, object) in file.objects.iter().enumerate() {
            let (mesh, dropped) = self.object(i, object, &file, &materials, &mut warnings)?;
            skipped += dropped;
            triangles += mesh.triangles.len() as u64;
            if triangles > max_triangles {
                return self.err(
                    &object.shape.referenced,
                    format!(
                        "the scene has {triangles} triangles up to this object; the limit is {max_triangles} (limits.triangles)"
                    ),
                );
            }
            meshes.push(mesh);
        }
        if skipped > 0 {
            warnings.push(format!(
                "{}: skipped {skipped} degenerate (zero-area) triangle(s)",
                self.path.display()
            ));
        }
        let mut cameras = Vec::new();
        for (name, spec) in &file.cameras.0 {
            cameras.push(self.camera(name, spec)?);
        }
        let environment = file
            .environment
            .as_ref()
            .map(|e| self.environment(e))
            .transpose()?;
        let sun = file.sun.as_ref().map(|s| self.sun(s)).transpose()?;
        let facade = match &file.facade {
            Some(f) => {
                let dir = self.dir.join(&f.value.asset.value);
                let asset = crate::asset::read_asset(&dir).map_err(|source| LoadError::Facade {
                    loc: self.loc(&f.value.asset.referenced),
                    dir: dir.clone(),
                    source: Box::new(source),
                })?;
                Some(super::FacadeInstance {
                    asset: std::sync::Arc::new(asset),
                    mode: f.value.mode,
                })
            }
            None => None,
        };
        Ok(Scene {
            source: self.path.to_path_buf(),
            materials,
            textures,
            meshes,
            cameras,
            environment,
            sun,
            facade,
            warnings,
            light_sampler: file.light_sampler,
        })
    }

    fn materials(&self, file: &SceneFile) -> Result<(Vec<Material>, Vec<Texture>)> {
        let mut out = Vec::new();
        // One decode per image and use, however many materials name it.
        let mut textures: Vec<(PathBuf, texture::Use, Texture)> = Vec::new();
        let mut texture = |at: &Spanned<String>, usage| -> Result<u32> {
            let path = self.dir.join(&at.value);
            if let Some(i) = textures
                .iter()
                .position(|(p, u, _)| *p == path && *u == usage)
            {
                return Ok(i as u32);
            }
            let t = texture::load(&path, usage).map_err(|source| match source {
                texture::TextureError::TooLarge(m) => LoadError::Input(InputError::new(
                    self.loc(&at.referenced),
                    format!("texture {}: {m}", path.display()),
                )),
                source => LoadError::Texture {
                    loc: self.loc(&at.referenced),
                    path: path.clone(),
                    source: Box::new(source),
                },
            })?;
            textures.push((path, usage, t));
            Ok(textures.len() as u32 - 1)
        };
        for (name, spec) in &file.materials.0 {
            let albedo = match (&spec.diffuse, &spec.texture) {
                (Some(d), None) => {
                    let a = d.value.0;
                    if a.iter().any(|c| *c > 1.0) {
                        return self.err(
                            &d.referenced,
                            format!("a diffuse albedo must be at most 1 per channel (energy conservation), found {a:?}"),
                        );
                    }
                    rgb(&d.value)
                }
                // Decoded 8-bit colour is in [0, 1]: energy is conserved by construction.
                (None, Some(_)) => Vec3::ONE,
                (Some(d), Some(_)) => {
                    return self.err(
                        &d.referenced,
                        "give one of `diffuse` and `texture` (a texture is the albedo)",
                    );
                }
                (None, None) => {
                    return self.err(
                        &name.referenced,
                        "a material needs `diffuse: [r, g, b]` or `texture: FILE`",
                    );
                }
            };
            let albedo_texture = spec
                .texture
                .as_ref()
                .map(|t| texture(t, texture::Use::Albedo))
                .transpose()?;
            let opacity = spec
                .mask
                .as_ref()
                .map(|t| texture(t, texture::Use::Opacity))
                .transpose()?;
            out.push(Material {
                name: name.value.clone(),
                albedo,
                albedo_texture,
                opacity,
                two_sided: spec.two_sided,
            });
        }
        Ok((out, textures.into_iter().map(|(_, _, t)| t).collect()))
    }

    /// Returns the world-space mesh and how many degenerate triangles were dropped;
    /// warns of what an OBJ gave for some corners only.
    fn object(
        &self,
        index: usize,
        spec: &ObjectSpec,
        file: &SceneFile,
        materials: &[Material],
        warnings: &mut Vec<String>,
    ) -> Result<(Mesh, usize)> {
        let name = spec
            .name
            .clone()
            .unwrap_or_else(|| format!("object{index}"));
        let at = &spec.shape.referenced;
        let shape = spec.shape.value;
        if let (Some(f), false) = (&spec.file, shape == ShapeKind::Obj) {
            return self.err(&f.referenced, "`file` is only valid with `shape: obj`");
        }
        if let Some(s) = &spec.subdivisions {
            if shape != ShapeKind::Sphere {
                return self.err(
                    &s.referenced,
                    "`subdivisions` is only valid with `shape: sphere`",
                );
            }
            if s.value > MAX_SPHERE_SUBDIVISIONS {
                return self.err(
                    &s.referenced,
                    format!(
                        "expected at most {MAX_SPHERE_SUBDIVISIONS} subdivisions, found {}",
                        s.value
                    ),
                );
            }
        }
        if let (Some(n), false) = (&spec.normals, shape == ShapeKind::Obj) {
            return self.err(
                &n.referenced,
                "`normals` is only valid with `shape: obj` (primitives are shaded flat)",
            );
        }
        let (mut normals, mut uvs) = (Vec::new(), Vec::new());
        let local = match shape {
            ShapeKind::Rectangle => primitives::rectangle(),
            ShapeKind::Cube => primitives::cube(),
            ShapeKind::Sphere => {
                primitives::sphere(spec.subdivisions.as_ref().map_or(4, |s| s.value))
            }
            ShapeKind::Obj => {
                let Some(f) = &spec.file else {
                    return self.err(
                        at,
                        "`shape: obj` needs `file: PATH` (relative to the scene file)",
                    );
                };
                let p = self.dir.join(&f.value);
                let obj = super::obj::load(&p).map_err(|e| match e.line {
                    Some(line) => InputError::new(FileLoc::new(&p, line, 1), e.message),
                    None => InputError::new(self.loc(&f.referenced), e.message),
                })?;
                for what in &obj.partial {
                    warnings.push(format!(
                        "{}: {what} are given for some face corners only, and not used",
                        p.display()
                    ));
                }
                if spec
                    .normals
                    .as_ref()
                    .is_none_or(|n| n.value == NormalsSpec::Vertex)
                {
                    normals = obj.normals;
                }
                uvs = obj.uvs;
                obj.shape
            }
        };

        let material = match &spec.material {
            Some(m) => match materials.iter().position(|x| x.name == m.value) {
                Some(i) => Some(i as u32),
                None => {
                    let known: Vec<&str> = file
                        .materials
                        .0
                        .iter()
                        .map(|(k, _)| k.value.as_str())
                        .collect();
                    return self.err(
                        &m.referenced,
                        format!(
                            "unknown material `{}`; the scene defines: {}",
                            m.value,
                            list_or_none(&known)
                        ),
                    );
                }
            },
            None if spec.emission.is_some() => None,
            None => {
                return self.err(
                    at,
                    "the object has no `material` (only pure emitters may omit it)",
                );
            }
        };

        if let Some(m) = material.map(|i| &materials[i as usize]) {
            let at = &spec
                .material
                .as_ref()
                .expect("a material was named")
                .referenced;
            if (m.albedo_texture.is_some() || m.opacity.is_some()) && uvs.is_empty() {
                return self.err(
                    at,
                    format!(
                        "material `{}` reads a texture, but this object has no texture coordinates (an OBJ with `vt`)",
                        m.name
                    ),
                );
            }
            if m.opacity.is_some() && spec.emission.is_some() {
                return self.err(
                    at,
                    format!(
                        "material `{}` has a `mask`, and an emitter can't be masked (light sampling would see its holes)",
                        m.name
                    ),
                );
            }
        }

        let matrix = match &spec.transform {
            Some(t) => transform::to_matrix(&t.value)
                .or_else(|e| self.err(e.at.as_ref().unwrap_or(&t.referenced), e.message))?,
            None => DMat4::IDENTITY,
        };
        // A mirroring transform reverses the winding; undo that so the front side stays
        // where the transformed normal points (as Mitsuba transforms normals).
        let mirrored = matrix.determinant() < 0.0;
        let flip = mirrored != spec.flip_normals;
        let positions: Vec<DVec3> = local
            .positions
            .iter()
            .map(|p| matrix.transform_point3(*p))
            .collect();
        let mut triangles = Vec::with_capacity(local.triangles.len());
        let mut dropped = 0;
        for &[a, b, c] in &local.triangles {
            let [pa, pb, pc] = [a, b, c].map(|i| positions[i as usize]);
            let n = (pb - pa).cross(pc - pa);
            if !n.is_finite() || n.length_squared() == 0.0 {
                dropped += 1;
                continue;
            }
            triangles.push(if flip { [a, c, b] } else { [a, b, c] });
        }
        // Normals transform by the inverse transpose; turned inside out, they turn too.
        let normal_matrix = DMat3::from_mat4(matrix).inverse().transpose();
        let side = if spec.flip_normals { -1.0 } else { 1.0 };
        let normals = normals
            .iter()
            .map(|n| ((normal_matrix * *n).normalize() * side).as_vec3())
            .collect();
        let emission = spec
            .emission
            .as_ref()
            .map(|e| rgb(&e.value))
            .filter(|e| e.max_element() > 0.0);
        Ok((
            Mesh {
                name,
                positions,
                triangles,
                normals,
                uvs,
                material,
                emission,
            },
            dropped,
        ))
    }

    fn camera(&self, name: &Spanned<String>, spec: &CameraSpec) -> Result<Camera> {
        let [w, h] = spec.resolution.value;
        if w == 0 || h == 0 {
            return self.err(
                &spec.resolution.referenced,
                format!("expected a resolution of at least 1x1 pixels, found {w}x{h}"),
            );
        }
        if let Err(m) = crate::settings::limits::check_image(w, h) {
            return self.err(&spec.resolution.referenced, m);
        }
        let fov = spec.fov.value.0;
        if !(fov > 0.0 && fov < 180.0) {
            return self.err(
                &spec.fov.referenced,
                format!("expected a field of view strictly between 0 and 180 degrees, found {fov}"),
            );
        }
        let near = spec.near.as_ref().map_or(0.01, |n| n.value.0);
        let far = spec.far.as_ref().map_or(1e4, |f| f.value.0);
        if near <= 0.0 {
            return self.err(
                &spec.near.as_ref().unwrap().referenced,
                format!("expected `near` > 0, found {near}"),
            );
        }
        if far <= near {
            let at = spec.far.as_ref().or(spec.near.as_ref()).unwrap();
            return self.err(
                &at.referenced,
                format!("expected `far` > `near`, found near {near}, far {far}"),
            );
        }

        let (position, left, up, forward) = if let Some(m) = &spec.to_world {
            if let Some(other) = spec
                .position
                .as_ref()
                .or(spec.look_at.as_ref())
                .or(spec.up.as_ref())
            {
                return self.err(
                    &other.referenced,
                    "`to_world` replaces `position`, `look_at` and `up`; give one or the other",
                );
            }
            let mat = transform::affine_matrix(&m.value).or_else(|e| self.err(&m.referenced, e))?;
            let col = |i: usize| mat.col(i).truncate();
            let (left, up, forward) = (col(0), col(1), col(2));
            if left.length() == 0.0 || up.length() == 0.0 || forward.length() == 0.0 {
                return self.err(&m.referenced, "the camera matrix has a zero column");
            }
            // Re-orthonormalise (Mitsuba matrices carry rounding like -4.37e-08).
            let forward = forward.normalize();
            let left = up.cross(forward).normalize();
            let up = forward.cross(left);
            (col(3), left, up, forward)
        } else {
            let (Some(pos), Some(target)) = (&spec.position, &spec.look_at) else {
                return self.err(
                    &name.referenced,
                    "a camera needs `position` and `look_at` (or a `to_world` matrix)",
                );
            };
            let (p, t) = (vec3(&pos.value), vec3(&target.value));
            let dir = t - p;
            if dir.length() <= 1e-12 * p.length().max(1.0) {
                return self.err(&target.referenced, format!("`look_at` {t} equals the camera `position`: the view direction is undefined"));
            }
            let forward = dir.normalize();
            let up_in = spec.up.as_ref().map_or(DVec3::Y, |u| vec3(&u.value));
            let left = up_in.cross(forward);
            if left.length() <= 1e-9 * up_in.length() {
                let at = spec.up.as_ref().map_or(&name.referenced, |u| &u.referenced);
                return self.err(at, format!("`up` {up_in} is parallel to the view direction {forward} (or zero): the camera roll is undefined"));
            }
            let left = left.normalize();
            (p, left, forward.cross(left), forward)
        };
        Ok(Camera {
            name: name.value.clone(),
            position,
            left,
            up,
            forward,
            fov_degrees: fov,
            fov_axis: spec.fov_axis,
            width: w,
            height: h,
            near,
            far,
        })
    }

    fn environment(&self, spec: &Spanned<EnvironmentSpec>) -> Result<Environment> {
        let e = &spec.value;
        let scale = match &e.scale {
            Some(s) if s.value.0 < 0.0 => {
                return self.err(
                    &s.referenced,
                    format!("expected a non-negative `scale`, found {}", s.value.0),
                );
            }
            Some(s) => s.value.0 as f32,
            None => 1.0,
        };
        match (&e.constant, &e.map) {
            (Some(c), None) => {
                if let Some(t) = &e.transform {
                    return self.err(&t.referenced, "a constant environment has no `transform`");
                }
                Ok(Environment::Constant(rgb(c) * scale))
            }
            (None, Some(map)) => {
                let path = self.dir.join(&map.value);
                let image =
                    crate::exr_io::read(&path).map_err(|source| LoadError::EnvironmentMap {
                        loc: self.loc(&map.referenced),
                        path: path.clone(),
                        source,
                    })?;
                let rgb = image.rgb().map_err(|m| {
                    InputError::new(
                        self.loc(&map.referenced),
                        format!("environment map {}: {m}", path.display()),
                    )
                })?;
                if let Some(bad) = rgb
                    .iter()
                    .position(|p| p.iter().any(|c| !c.is_finite() || *c < 0.0))
                {
                    return self.err(
                        &map.referenced,
                        format!(
                            "environment map {} has a negative or non-finite texel at x={}, y={}",
                            path.display(),
                            bad % image.width,
                            bad / image.width
                        ),
                    );
                }
                let to_world = match &e.transform {
                    Some(t) => {
                        let m = transform::to_matrix(&t.value).or_else(|e| {
                            self.err(e.at.as_ref().unwrap_or(&t.referenced), e.message)
                        })?;
                        let r = DMat3::from_mat4(m);
                        let err = (r.transpose() * r - DMat3::IDENTITY)
                            .to_cols_array()
                            .iter()
                            .fold(0.0f64, |a, b| a.max(b.abs()));
                        if err > 1e-4 || r.determinant() < 0.0 {
                            return self.err(&t.referenced, "an environment `transform` must be a rotation (no scale or mirror)");
                        }
                        r
                    }
                    None => DMat3::IDENTITY,
                };
                Ok(Environment::Map(EnvironmentMap {
                    path,
                    width: image.width,
                    height: image.height,
                    texels: rgb
                        .into_iter()
                        .map(|p| Vec3::from_array(p) * scale)
                        .collect(),
                    to_world,
                }))
            }
            _ => self.err(
                &spec.referenced,
                "an environment needs exactly one of `constant: [r, g, b]` and `map: FILE.exr`",
            ),
        }
    }

    fn sun(&self, spec: &Spanned<SunSpec>) -> Result<Sun> {
        let s = &spec.value;
        let direction = vec3(&s.direction.value);
        if direction.length_squared() == 0.0 {
            return self.err(
                &s.direction.referenced,
                "the sun `direction` must not be the zero vector",
            );
        }
        let diameter = s.angular_diameter.as_ref().map_or(0.53, |d| d.value.0);
        if !(diameter > 0.0 && diameter < 180.0) {
            let at = &s.angular_diameter.as_ref().unwrap().referenced;
            return self.err(at, format!("expected an `angular_diameter` strictly between 0 and 180 degrees, found {diameter}"));
        }
        let half = (diameter / 2.0).to_radians();
        // A disk of radiance L subtending half-angle h gives irradiance L * pi * sin^2(h)
        // on a surface facing it.
        let radiance = match (&s.radiance, &s.irradiance) {
            (Some(l), None) => rgb(l),
            (None, Some(e)) => rgb(e) / (std::f64::consts::PI * half.sin().powi(2)) as f32,
            _ => {
                return self.err(
                    &spec.referenced,
                    "a sun needs exactly one of `radiance` and `irradiance`",
                );
            }
        };
        Ok(Sun {
            direction: direction.normalize(),
            radiance,
            cos_half_angle: half.cos(),
        })
    }
}

fn list_or_none(names: &[&str]) -> String {
    if names.is_empty() {
        "(none)".to_string()
    } else {
        names
            .iter()
            .map(|n| format!("`{n}`"))
            .collect::<Vec<_>>()
            .join(", ")
    }
}
