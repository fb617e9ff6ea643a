//! A face's mesh as data ([`FaceMesh`]) and `facade.mesh`, the compact binary the renderer
//! loads (layout in [`write_binary`]).

use super::AssetError;
use crate::cubemap::Face;
use crate::error::{IoContext, IoOp};
use glam::{DVec3, Vec3};
use std::path::Path;

pub(crate) const MESH_MAGIC: &[u8; 8] = b"FACADEM1";
const MESH_VERSION: u32 = 1;

/// One face's mesh. Positions are relative to the capture point (kept apart in f64), so
/// f32 holds them at full relative precision however far the set is from the origin.
#[derive(Debug, Clone, PartialEq)]
pub struct FaceMesh {
    pub face: Face,
    pub positions: Vec<Vec3>,
    /// (x / R, y / R): the vertex's place in the face image, v pointing down.
    pub uvs: Vec<[f32; 2]>,
    /// Front side (counter-clockwise) towards the capture point.
    pub triangles: Vec<[u32; 3]>,
}

/// `facade.mesh`, little-endian:
///
/// ```text
/// magic   8 bytes  "FACADEM1"
/// u32     version (1)
/// f64 x3  capture point (world)
/// u32     face resolution R
/// u32     number of faces (6), then per face, in px nx py ny pz nz order:
///   u32     face index (0..6)
///   u32     vertex count V, u32 triangle count N
///   f32 x3V positions relative to the capture point
///   f32 x2V uv (x / R, y / R in the face image, v down)
///   u32 x3N triangle vertex indices (front side, counter-clockwise, faces the capture point)
/// ```
pub fn write_binary(at: DVec3, resolution: u32, meshes: &[FaceMesh]) -> Vec<u8> {
    let mut b = Vec::new();
    b.extend_from_slice(MESH_MAGIC);
    b.extend_from_slice(&MESH_VERSION.to_le_bytes());
    for c in at.to_array() {
        b.extend_from_slice(&c.to_le_bytes());
    }
    b.extend_from_slice(&resolution.to_le_bytes());
    b.extend_from_slice(&(meshes.len() as u32).to_le_bytes());
    for m in meshes {
        b.extend_from_slice(&(m.face.index() as u32).to_le_bytes());
        b.extend_from_slice(&(m.positions.len() as u32).to_le_bytes());
        b.extend_from_slice(&(m.triangles.len() as u32).to_le_bytes());
        for p in &m.positions {
            for c in p.to_array() {
                b.extend_from_slice(&c.to_le_bytes());
            }
        }
        for uv in &m.uvs {
            for c in uv {
                b.extend_from_slice(&c.to_le_bytes());
            }
        }
        for t in &m.triangles {
            for v in t {
                b.extend_from_slice(&v.to_le_bytes());
            }
        }
    }
    b
}

/// Reads `facade.mesh`: the capture point, the face resolution and the meshes. Errors
/// name the file and the byte offset.
pub fn read_binary(path: &Path) -> Result<(DVec3, u32, Vec<FaceMesh>), AssetError> {
    let bytes = crate::fsread::read(path).io(IoOp::Read, path)?;
    let mut r = Reader {
        b: &bytes,
        at: 0,
        path,
    };
    if r.take(8)? != MESH_MAGIC {
        return Err(r.err("not a Facade mesh (bad magic)"));
    }
    let version = r.u32()?;
    if version != MESH_VERSION {
        return Err(r.err(&format!("unsupported Facade mesh version {version}")));
    }
    let at = DVec3::new(r.f64()?, r.f64()?, r.f64()?);
    let resolution = r.u32()?;
    let faces = r.u32()?;
    let mut meshes = Vec::new();
    for _ in 0..faces {
        let fi = r.u32()? as usize;
        let face = *Face::ALL
            .get(fi)
            .ok_or_else(|| r.err(&format!("bad face index {fi}")))?;
        let (nv, nt) = (r.u32()? as usize, r.u32()? as usize);
        if nv.saturating_mul(20).saturating_add(nt.saturating_mul(12)) > bytes.len() - r.at {
            return Err(r.err("truncated"));
        }
        let mut positions = Vec::with_capacity(nv);
        for _ in 0..nv {
            let p = Vec3::new(r.f32()?, r.f32()?, r.f32()?);
            if !p.is_finite() {
                return Err(r.err("non-finite vertex"));
            }
            positions.push(p);
        }
        let mut uvs = Vec::with_capacity(nv);
        for _ in 0..nv {
            uvs.push([r.f32()?, r.f32()?]);
        }
        let mut triangles = Vec::with_capacity(nt);
        for _ in 0..nt {
            let t = [r.u32()?, r.u32()?, r.u32()?];
            if t.iter().any(|v| *v as usize >= nv) {
                return Err(r.err("triangle index out of range"));
            }
            triangles.push(t);
        }
        meshes.push(FaceMesh {
            face,
            positions,
            uvs,
            triangles,
        });
    }
    if r.at != bytes.len() {
        return Err(r.err("trailing bytes"));
    }
    Ok((at, resolution, meshes))
}

struct Reader<'a> {
    b: &'a [u8],
    at: usize,
    path: &'a Path,
}

impl Reader<'_> {
    fn err(&self, problem: &str) -> AssetError {
        AssetError::Mesh {
            path: self.path.to_path_buf(),
            offset: self.at,
            problem: problem.to_string(),
        }
    }
    fn take(&mut self, n: usize) -> Result<&[u8], AssetError> {
        if self.at + n > self.b.len() {
            return Err(self.err("truncated"));
        }
        let s = &self.b[self.at..self.at + n];
        self.at += n;
        Ok(s)
    }
    fn u32(&mut self) -> Result<u32, AssetError> {
        Ok(u32::from_le_bytes(self.take(4)?.try_into().unwrap()))
    }
    fn f32(&mut self) -> Result<f32, AssetError> {
        Ok(f32::from_le_bytes(self.take(4)?.try_into().unwrap()))
    }
    fn f64(&mut self) -> Result<f64, AssetError> {
        Ok(f64::from_le_bytes(self.take(8)?.try_into().unwrap()))
    }
}
