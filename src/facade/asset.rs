//! The directory that is a Facade:
//!
//! - `face_{px,nx,py,ny,pz,nz}.exr`: R G B A Z, float32, R x R (the captured faces);
//! - `corners_{face}.exr`: Z, float32, (R + 1) x (R + 1): depth at each pixel corner;
//! - `facade.usda`: USD ASCII, one `Mesh` per face bound to a `UsdPreviewSurface` whose
//!   emissiveColor reads that face's EXR through its `st` primvar;
//! - `facade.mesh`: the compact binary the renderer loads (layout in [`write_binary`]);
//! - `facade.obj`: the six meshes in world space, for a quick look in any viewer;
//! - `manifest.json`: how it was made and the SHA-256 of every other file.
//!
//! The directory is written under a temporary name and renamed into place, so a reader
//! never sees half an asset.

use super::capture::FaceCapture;
use super::mesh::FaceMesh;
use crate::cubemap::Face;
use crate::atomic::write_bytes_atomically;
use crate::error::{Error, FileLoc, Result};
use crate::exr_io::{self, ChannelSamples, OutChannel, Window};
use glam::{DVec3, Vec3};
use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

pub const MESH_MAGIC: &[u8; 8] = b"FACADEM1";
pub const MANIFEST: &str = "manifest.json";

pub fn face_image_name(face: Face) -> String {
    format!("face_{}.exr", face.name())
}

pub fn corners_name(face: Face) -> String {
    format!("corners_{}.exr", face.name())
}

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct FaceSummary {
    pub face: String,
    pub vertices: usize,
    pub triangles: usize,
    pub discontinuities: usize,
    pub max_depth_error: f64,
    pub mean_depth_error: f64,
    pub uncovered: f64,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Manifest {
    pub format: String,
    pub version: u32,
    pub capture_point: [f64; 3],
    pub resolution: u32,
    pub tiles: u32,
    pub spp: u32,
    pub seed: u64,
    pub max_depth: i32,
    pub mesh: String,
    pub discontinuity: String,
    pub sky_distance: f64,
    pub triangles: usize,
    /// Nearest and farthest finite captured depth over all faces (None: all sky).
    pub depth_range: Option<[f64; 2]>,
    pub faces: Vec<FaceSummary>,
    pub bake_seconds: f64,
    pub rays: u64,
    /// SHA-256 (hex) of every other file of the asset.
    pub files: BTreeMap<String, String>,
}

pub fn sha256_hex(bytes: &[u8]) -> String {
    let digest = Sha256::digest(bytes);
    let mut s = String::with_capacity(64);
    for b in digest {
        let _ = write!(s, "{b:02x}");
    }
    s
}

/// Everything needed to write an asset.
pub struct AssetContent<'a> {
    pub captures: &'a [FaceCapture],
    pub meshes: &'a [FaceMesh],
    pub manifest: Manifest,
}

/// Writes the asset to `dir` (replacing an older one there) through a temporary sibling.
pub fn write_asset(dir: &Path, content: AssetContent) -> Result<Manifest> {
    let AssetContent {
        captures,
        meshes,
        mut manifest,
    } = content;
    let name = dir
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "facade".into());
    let parent = dir
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    std::fs::create_dir_all(parent).map_err(|e| Error::output(parent, e))?;
    let tmp = parent.join(format!(".{name}.tmp-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&tmp);
    std::fs::create_dir_all(&tmp).map_err(|e| Error::output(&tmp, e))?;
    let result = (|| -> Result<Manifest> {
        let res = manifest.resolution;
        for c in captures {
            let p = tmp.join(face_image_name(c.face));
            let window = Window {
                x: 0,
                y: 0,
                width: res,
                height: res,
                full_width: res,
                full_height: res,
            };
            exr_io::write_rgbaz(&p, window, &c.rgba, &c.z).map_err(|e| Error::output(&p, e))?;
            let p = tmp.join(corners_name(c.face));
            let window = Window {
                x: 0,
                y: 0,
                width: res + 1,
                height: res + 1,
                full_width: res + 1,
                full_height: res + 1,
            };
            exr_io::write(
                &p,
                window,
                vec![OutChannel {
                    name: "Z".into(),
                    samples: ChannelSamples::F32(c.corners.clone()),
                }],
            )
            .map_err(|e| Error::output(&p, e))?;
        }
        let at = DVec3::from_array(manifest.capture_point);
        write_file(&tmp.join("facade.mesh"), &write_binary(at, res, meshes))?;
        write_file(&tmp.join("facade.usda"), usda(at, meshes).as_bytes())?;
        write_file(&tmp.join("facade.obj"), obj(at, meshes).as_bytes())?;
        manifest.files.clear();
        let mut names: Vec<String> = std::fs::read_dir(&tmp)
            .map_err(|e| Error::output(&tmp, e))?
            .filter_map(|e| e.ok())
            .map(|e| e.file_name().to_string_lossy().into_owned())
            .collect();
        names.sort();
        for n in names {
            let bytes = std::fs::read(tmp.join(&n)).map_err(|e| Error::output(&tmp.join(&n), e))?;
            manifest.files.insert(n, sha256_hex(&bytes));
        }
        let json =
            serde_json::to_string_pretty(&manifest).map_err(|e| Error::Internal(e.to_string()))?;
        write_file(&tmp.join(MANIFEST), json.as_bytes())?;
        Ok(manifest)
    })();
    let manifest = match result {
        Ok(m) => m,
        Err(e) => {
            let _ = std::fs::remove_dir_all(&tmp);
            return Err(e);
        }
    };
    // Swap in: move any old asset aside, rename the new one, then delete the old.
    let old = parent.join(format!(".{name}.old-{}", std::process::id()));
    if dir.exists() {
        std::fs::rename(dir, &old).map_err(|e| Error::output(dir, e))?;
    }
    std::fs::rename(&tmp, dir).map_err(|e| Error::output(dir, e))?;
    let _ = std::fs::remove_dir_all(&old);
    Ok(manifest)
}

fn write_file(path: &Path, bytes: &[u8]) -> Result<()> {
    write_bytes_atomically(path, bytes).map_err(|e| Error::output(path, e))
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
    b.extend_from_slice(&1u32.to_le_bytes());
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

/// Reads `facade.mesh`; errors name the file and the byte offset.
pub fn read_binary(path: &Path) -> Result<(DVec3, u32, Vec<FaceMesh>)> {
    let bytes = std::fs::read(path).map_err(|e| {
        Error::input(
            FileLoc::file_only(path),
            format!("cannot read Facade mesh: {e}"),
        )
    })?;
    let mut r = Reader {
        b: &bytes,
        at: 0,
        path,
    };
    if r.take(8)? != MESH_MAGIC {
        return Err(r.err("not a Facade mesh (bad magic)"));
    }
    let version = r.u32()?;
    if version != 1 {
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
            discontinuities: 0,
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
    fn err(&self, m: &str) -> Error {
        Error::input(
            FileLoc::file_only(self.path),
            format!("{m} at byte {}", self.at),
        )
    }
    fn take(&mut self, n: usize) -> Result<&[u8]> {
        if self.at + n > self.b.len() {
            return Err(self.err("truncated"));
        }
        let s = &self.b[self.at..self.at + n];
        self.at += n;
        Ok(s)
    }
    fn u32(&mut self) -> Result<u32> {
        Ok(u32::from_le_bytes(self.take(4)?.try_into().unwrap()))
    }
    fn f32(&mut self) -> Result<f32> {
        Ok(f32::from_le_bytes(self.take(4)?.try_into().unwrap()))
    }
    fn f64(&mut self) -> Result<f64> {
        Ok(f64::from_le_bytes(self.take(8)?.try_into().unwrap()))
    }
}

fn usd_float(v: f32) -> String {
    // Shortest round-trip form; USD reads it back exactly.
    format!("{v:?}")
}

/// USD ASCII: the six meshes under one Xform at the capture point, each bound to its own
/// emissive UsdPreviewSurface textured by its face image.
pub fn usda(at: DVec3, meshes: &[FaceMesh]) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "#usda 1.0\n(\n    defaultPrim = \"Facade\"\n    metersPerUnit = 1\n    upAxis = \"Y\"\n    doc = \"A Facade baked by facade: six faces of captured radiance on depth-displaced meshes.\"\n)\n"
    );
    let _ = writeln!(s, "def Xform \"Facade\" (\n    kind = \"component\"\n)\n{{");
    let _ = writeln!(
        s,
        "    double3 xformOp:translate = ({:?}, {:?}, {:?})",
        at.x, at.y, at.z
    );
    let _ = writeln!(
        s,
        "    uniform token[] xformOpOrder = [\"xformOp:translate\"]\n"
    );
    let _ = writeln!(s, "    def Scope \"Materials\"\n    {{");
    for m in meshes {
        let f = m.face.name();
        let base = format!("/Facade/Materials/face_{f}");
        let _ = writeln!(
            s,
            r#"        def Material "face_{f}"
        {{
            token outputs:surface.connect = <{base}/Surface.outputs:surface>

            def Shader "Surface"
            {{
                uniform token info:id = "UsdPreviewSurface"
                color3f inputs:diffuseColor = (0, 0, 0)
                color3f inputs:emissiveColor.connect = <{base}/Radiance.outputs:rgb>
                token outputs:surface
            }}

            def Shader "Radiance"
            {{
                uniform token info:id = "UsdUVTexture"
                asset inputs:file = @./{img}@
                token inputs:sourceColorSpace = "raw"
                float2 inputs:st.connect = <{base}/St.outputs:result>
                token inputs:wrapS = "clamp"
                token inputs:wrapT = "clamp"
                float3 outputs:rgb
            }}

            def Shader "St"
            {{
                uniform token info:id = "UsdPrimvarReader_float2"
                string inputs:varname = "st"
                float2 outputs:result
            }}
        }}
"#,
            img = face_image_name(m.face)
        );
    }
    let _ = writeln!(s, "    }}\n");
    for m in meshes {
        let f = m.face.name();
        let (mut lo, mut hi) = (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY));
        for p in &m.positions {
            lo = lo.min(*p);
            hi = hi.max(*p);
        }
        if m.positions.is_empty() {
            lo = Vec3::ZERO;
            hi = Vec3::ZERO;
        }
        let _ = writeln!(
            s,
            "    def Mesh \"face_{f}\" (\n        prepend apiSchemas = [\"MaterialBindingAPI\"]\n    )\n    {{"
        );
        let _ = writeln!(s, "        uniform bool doubleSided = 0");
        let _ = writeln!(
            s,
            "        float3[] extent = [({}, {}, {}), ({}, {}, {})]",
            usd_float(lo.x),
            usd_float(lo.y),
            usd_float(lo.z),
            usd_float(hi.x),
            usd_float(hi.y),
            usd_float(hi.z)
        );
        let counts = vec!["3"; m.triangles.len()].join(", ");
        let _ = writeln!(s, "        int[] faceVertexCounts = [{counts}]");
        let idx: Vec<String> = m
            .triangles
            .iter()
            .flat_map(|t| t.iter().map(|v| v.to_string()))
            .collect();
        let _ = writeln!(s, "        int[] faceVertexIndices = [{}]", idx.join(", "));
        let pts: Vec<String> = m
            .positions
            .iter()
            .map(|p| {
                format!(
                    "({}, {}, {})",
                    usd_float(p.x),
                    usd_float(p.y),
                    usd_float(p.z)
                )
            })
            .collect();
        let _ = writeln!(s, "        point3f[] points = [{}]", pts.join(", "));
        // USD's st has v up; the face images have row 0 at the top.
        let st: Vec<String> = m
            .uvs
            .iter()
            .map(|[u, v]| format!("({}, {})", usd_float(*u), usd_float(1.0 - *v)))
            .collect();
        let _ = writeln!(
            s,
            "        texCoord2f[] primvars:st = [{}] (\n            interpolation = \"vertex\"\n        )",
            st.join(", ")
        );
        let _ = writeln!(s, "        uniform token subdivisionScheme = \"none\"");
        let _ = writeln!(
            s,
            "        rel material:binding = </Facade/Materials/face_{f}>"
        );
        let _ = writeln!(s, "    }}\n");
    }
    let _ = writeln!(s, "}}");
    s
}

/// Wavefront OBJ of the six meshes in world space (one group per face), with UVs.
pub fn obj(at: DVec3, meshes: &[FaceMesh]) -> String {
    let mut s = String::from("# Facade meshes, world space; one group per face\n");
    let mut base = 1usize;
    for m in meshes {
        let _ = writeln!(s, "g face_{}", m.face.name());
        for p in &m.positions {
            let w = at + p.as_dvec3();
            let _ = writeln!(s, "v {} {} {}", w.x, w.y, w.z);
        }
        for [u, v] in &m.uvs {
            let _ = writeln!(s, "vt {u} {}", 1.0 - v);
        }
        for t in &m.triangles {
            let [a, b, c] = t.map(|v| v as usize + base);
            let _ = writeln!(s, "f {a}/{a} {b}/{b} {c}/{c}");
        }
        base += m.positions.len();
    }
    s
}

/// A loaded Facade: its meshes and the radiance of its faces.
pub struct FacadeAsset {
    pub dir: PathBuf,
    pub manifest: Manifest,
    pub at: DVec3,
    pub resolution: u32,
    pub meshes: Vec<FaceMesh>,
    /// Per face (Face::ALL order), R x R linear RGB, row 0 at the top.
    pub radiance: Vec<Vec<Vec3>>,
}

/// Loads an asset, checking every file against the manifest's hashes.
pub fn read_asset(dir: &Path) -> Result<FacadeAsset> {
    let mpath = dir.join(MANIFEST);
    let loc = FileLoc::file_only(&mpath);
    let text = std::fs::read_to_string(&mpath)
        .map_err(|e| Error::input(loc.clone(), format!("cannot read the Facade manifest: {e}")))?;
    let manifest: Manifest = serde_json::from_str(&text).map_err(|e| {
        Error::input(
            FileLoc::new(&mpath, e.line() as u64, e.column() as u64),
            format!("malformed Facade manifest: {e}"),
        )
    })?;
    for (name, hash) in &manifest.files {
        let p = dir.join(name);
        let bytes = std::fs::read(&p).map_err(|e| {
            Error::input(
                FileLoc::file_only(&p),
                format!("cannot read Facade file: {e}"),
            )
        })?;
        if &sha256_hex(&bytes) != hash {
            return Err(Error::input(
                FileLoc::file_only(&p),
                "does not match the SHA-256 in manifest.json: the asset is corrupt or was edited; bake it again",
            ));
        }
    }
    let (at, resolution, meshes) = read_binary(&dir.join("facade.mesh"))?;
    let mut radiance = Vec::new();
    for face in Face::ALL {
        let p = dir.join(face_image_name(face));
        let img = exr_io::read(&p).map_err(|m| Error::input(FileLoc::file_only(&p), m))?;
        if img.width != resolution as usize || img.height != resolution as usize {
            return Err(Error::input(
                FileLoc::file_only(&p),
                format!(
                    "expected a {resolution}x{resolution} face, found {}x{}",
                    img.width, img.height
                ),
            ));
        }
        radiance.push(
            img.rgb()
                .map_err(|m| Error::input(FileLoc::file_only(&p), m))?
                .into_iter()
                .map(Vec3::from_array)
                .collect(),
        );
    }
    Ok(FacadeAsset {
        dir: dir.to_path_buf(),
        manifest,
        at,
        resolution,
        meshes,
        radiance,
    })
}
