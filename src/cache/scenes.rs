//! The scenes tasks render (a sequence's set, its shots' foregrounds), resolved and stored
//! by content hash, so that a node holding only the cache can run any task: the set's
//! YAML, OBJ and EXR files need not be there. Written by whoever plans a run into the
//! cache (`facade run`, `facade export openjd`), read by the tasks; a stored scene is
//! checked against its name (its content hash) on every read.
//!
//! `scenes/<content hash>.scene`: a format line, then the scene in postcard (compact
//! serde binary; a 1.3M-triangle set is ~40 MB, against ~150 MB as JSON).

use super::{Cache, CacheError, Result};
use crate::error::{IoContext, IoOp};
use crate::hash::ContentHash;
use crate::scene::Scene;
use std::fs;
use std::path::PathBuf;

const FORMAT: &[u8] = b"facade-scene-v3\n";

impl Cache {
    fn scene_path(&self, hash: &ContentHash) -> PathBuf {
        self.root
            .join("scenes")
            .join(format!("{}.scene", hash.hex()))
    }

    /// Stores `scene` under its content hash, unless a whole copy is there already (a
    /// copy that doesn't read back as this scene is replaced). Returns the hash.
    ///
    /// # Panics
    /// If the scene places a Facade: sets and foregrounds don't (the sequence loader
    /// refuses them), and a Facade is an asset in the cache, not part of a scene.
    pub(crate) fn put_scene(&self, scene: &Scene) -> Result<ContentHash> {
        assert!(scene.facade.is_none(), "stored scenes place no Facade");
        let hash = scene.content_hash();
        if self.scene(&hash).is_ok() {
            return Ok(hash);
        }
        let path = self.scene_path(&hash);
        let mut bytes = FORMAT.to_vec();
        bytes.extend(postcard::to_stdvec(scene).expect("a scene serialises"));
        if let Some(dir) = path.parent() {
            fs::create_dir_all(dir).io(IoOp::Create, dir)?;
        }
        crate::atomic::write_bytes_atomically(&path, &bytes).io(IoOp::Write, &path)?;
        Ok(hash)
    }

    /// The scene stored under `hash`, checked to be that scene.
    pub(crate) fn scene(&self, hash: &ContentHash) -> Result<Scene> {
        let path = self.scene_path(hash);
        let bytes = fs::read(&path).map_err(|e| match e.kind() {
            std::io::ErrorKind::NotFound => CacheError::NoScene {
                hash: *hash,
                root: self.root.clone(),
            },
            _ => crate::error::IoError::new(IoOp::Read, &path, e).into(),
        })?;
        let corrupt = |why: &str| CacheError::CorruptScene {
            path: path.clone(),
            reason: why.to_string(),
        };
        let body = bytes
            .strip_prefix(FORMAT)
            .ok_or_else(|| corrupt("not a stored scene of this version"))?;
        let scene: Scene = postcard::from_bytes(body).map_err(|e| corrupt(&e.to_string()))?;
        if scene.content_hash() != *hash {
            return Err(corrupt("its content does not match its name"));
        }
        well_formed(&scene).map_err(|why| corrupt(&why))?;
        Ok(scene)
    }

    /// Every stored scene's hash.
    pub(crate) fn scene_hashes(&self) -> Vec<ContentHash> {
        fs::read_dir(self.root.join("scenes"))
            .into_iter()
            .flatten()
            .filter_map(|e| e.ok())
            .filter_map(|e| {
                let name = e.file_name().to_string_lossy().into_owned();
                ContentHash::parse(name.strip_suffix(".scene")?)
            })
            .collect()
    }

    pub(crate) fn remove_scene(&self, hash: &ContentHash) {
        let _ = fs::remove_file(self.scene_path(hash));
    }
}

/// What the renderer indexes with, unchecked, in range: every triangle's vertices, every
/// mesh's material, per-vertex normals and texture coordinates (one per vertex, or none),
/// every material's textures (of the kind it reads them as), texels of textures and of
/// an environment map. A scene the loader made always is;
/// a stored one is checked, since its name (a hash of the same data) can't vouch for it.
fn well_formed(scene: &Scene) -> std::result::Result<(), String> {
    for m in &scene.meshes {
        if let Some(t) = m
            .triangles
            .iter()
            .find(|t| t.iter().any(|&i| i as usize >= m.positions.len()))
        {
            return Err(format!(
                "mesh `{}` has a triangle {t:?} past its {} vertices",
                m.name,
                m.positions.len()
            ));
        }
        if let Some(i) = m.material.filter(|&i| i as usize >= scene.materials.len()) {
            return Err(format!(
                "mesh `{}` has material {i} of {}",
                m.name,
                scene.materials.len()
            ));
        }
        for (what, len) in [("normals", m.normals.len()), ("uvs", m.uvs.len())] {
            if len != 0 && len != m.positions.len() {
                return Err(format!(
                    "mesh `{}` has {len} {what} for {} vertices",
                    m.name,
                    m.positions.len()
                ));
            }
        }
        let textured = m.material.is_some_and(|i| {
            let mat = &scene.materials[i as usize];
            mat.albedo_texture.is_some() || mat.opacity.is_some()
        });
        if textured && m.uvs.is_empty() {
            return Err(format!(
                "mesh `{}` has a textured material and no texture coordinates",
                m.name
            ));
        }
    }
    for mat in &scene.materials {
        for (i, rgb) in [(mat.albedo_texture, true), (mat.opacity, false)] {
            let Some(i) = i else { continue };
            match scene.textures.get(i as usize).map(|t| &t.texels) {
                Some(crate::scene::Texels::Rgb(_)) if rgb => {}
                Some(crate::scene::Texels::Scalar(_)) if !rgb => {}
                _ => {
                    return Err(format!(
                        "material `{}` reads texture {i} of {} as {}",
                        mat.name,
                        scene.textures.len(),
                        if rgb { "an albedo" } else { "a mask" }
                    ));
                }
            }
        }
    }
    for t in &scene.textures {
        let texels = match &t.texels {
            crate::scene::Texels::Rgb(v) => v.len(),
            crate::scene::Texels::Scalar(v) => v.len(),
        };
        if t.width == 0
            || t.height == 0
            || (t.width as usize).checked_mul(t.height as usize) != Some(texels)
        {
            return Err(format!(
                "texture {} is {}x{} with {texels} texels",
                t.path.display(),
                t.width,
                t.height
            ));
        }
    }
    if let Some(crate::scene::Environment::Map(e)) = &scene.environment
        && (e.width == 0 || e.height == 0 || e.width.checked_mul(e.height) != Some(e.texels.len()))
    {
        return Err(format!(
            "its environment map is {}x{} with {} texels",
            e.width,
            e.height,
            e.texels.len()
        ));
    }
    Ok(())
}
