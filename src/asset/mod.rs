//! The Facade asset format: the data a Facade is made of and the files that hold it. No
//! capture, meshing or rendering here (that is `facade`, above the renderer); this layer
//! sits below `scene`, which places an asset in a scene, and `render`, which draws it.
//!
//! - [`FaceCapture`]: one captured face (radiance, alpha, depth, corner depths);
//! - [`FaceMesh`] and `facade.mesh`, its binary form ([`mesh`]);
//! - the asset directory ([`write_asset`], [`read_asset`]):
//!   - `face_{px,nx,py,ny,pz,nz}.exr`: R G B A Z, float32, R x R (the captured faces);
//!   - `corners_{face}.exr`: Z, float32, (R + 1) x (R + 1): depth at each pixel corner;
//!   - `facade.usda`: USD ASCII, one `Mesh` per face bound to a `UsdPreviewSurface` whose
//!     emissiveColor reads that face's EXR through its `st` primvar ([`text`]);
//!   - `facade.mesh`: the compact binary the renderer loads;
//!   - `facade.obj`: the six meshes in world space, for a quick look in any viewer;
//!   - `manifest.json`: how it was made and the SHA-256 of every other file.
//!
//! The directory is written under a temporary name and renamed into place, so a reader
//! never sees half an asset.

pub(crate) mod mesh;
pub(crate) mod text;

pub use mesh::{FaceMesh, read_binary, write_binary};

use crate::atomic::write_bytes_atomically;
use crate::cubemap::Face;
use crate::error::{Culprit, FileLoc, IoContext, IoError, IoOp};
use crate::exr_io::{self, ChannelSamples, OutChannel, Window};
use crate::settings::FacadeSettings;
use glam::{DVec3, Vec3};
use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

pub(crate) const MANIFEST: &str = "manifest.json";

/// Why an asset could not be written or used.
#[derive(Debug, thiserror::Error)]
pub enum AssetError {
    /// A file or folder of the asset could not be read, written, listed or renamed.
    #[error(transparent)]
    Io(#[from] IoError),
    #[error("{loc}: malformed Facade manifest: {source}")]
    Manifest {
        loc: FileLoc,
        #[source]
        source: serde_json::Error,
    },
    #[error("{}: not a Facade asset manifest (format `{found}`)", path.display())]
    NotAnAsset { path: PathBuf, found: String },
    #[error("{}: Facade asset version {found}; this build reads version {expected} only: bake it again", path.display())]
    Version {
        path: PathBuf,
        found: u32,
        expected: u32,
    },
    #[error("{}: does not match the SHA-256 in manifest.json: the asset is corrupt or was edited; bake it again", path.display())]
    Corrupt { path: PathBuf },
    /// The manifest lists a file that is not a plain name in the asset's own folder.
    #[error("{}: lists the file `{name}`, which is not a file of the asset's folder", path.display())]
    OutsideFile { path: PathBuf, name: String },
    #[error("{}: {problem} at byte {offset}", path.display())]
    Mesh {
        path: PathBuf,
        offset: usize,
        problem: String,
    },
    #[error("{}: cannot read the image: {source}", path.display())]
    Image {
        path: PathBuf,
        #[source]
        source: exr::error::Error,
    },
    #[error("{}: the image has no `{channel}` channel", path.display())]
    MissingChannel {
        path: PathBuf,
        channel: &'static str,
    },
    #[error("{}: expected a {expected}x{expected} face, found {width}x{height}", path.display())]
    FaceSize {
        path: PathBuf,
        expected: u32,
        width: usize,
        height: usize,
    },
}

impl AssetError {
    /// An asset that can't be read or is malformed is the input's fault; failing to write
    /// one is the machine's.
    pub(crate) fn culprit(&self) -> Culprit {
        match self {
            AssetError::Io(e) if e.op != IoOp::Read => Culprit::Machine,
            _ => Culprit::Input,
        }
    }
}

/// A whole captured face.
#[derive(Debug, Clone, PartialEq)]
pub struct FaceCapture {
    pub face: Face,
    pub resolution: u32,
    /// R x R linear RGB radiance and alpha, row 0 at the top.
    pub rgba: Vec<[f32; 4]>,
    /// R x R axis depth through each pixel centre (+inf: sky).
    pub z: Vec<f32>,
    /// (R + 1) x (R + 1) axis depths along each pixel corner's own ray.
    pub corners: Vec<f32>,
}

impl FaceCapture {
    #[inline]
    pub(crate) fn corner(&self, i: u32, j: u32) -> f32 {
        self.corners[(j * (self.resolution + 1) + i) as usize]
    }
}

pub(crate) fn face_image_name(face: Face) -> String {
    format!("face_{}.exr", face.name())
}

pub(crate) fn corners_name(face: Face) -> String {
    format!("corners_{}.exr", face.name())
}

/// One face's line in the manifest: its mesh and how well it follows the captured depth.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct FaceSummary {
    pub face: Face,
    pub vertices: usize,
    pub triangles: usize,
    pub discontinuities: usize,
    pub max_depth_error: f64,
    pub mean_depth_error: f64,
    pub uncovered: f64,
}

/// `manifest.json`: what the asset was made with and of, and nothing that depends on when
/// or where it was made (no timings), so baking the same set with the same settings gives
/// the same bytes.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Manifest {
    /// Always [`Manifest::FORMAT`].
    pub format: String,
    /// [`Manifest::VERSION`]; a reader refuses any other.
    pub version: u32,
    /// How the faces were captured and meshed: the one value every tile ran with.
    pub settings: FacadeSettings,
    /// Where sky vertices went.
    pub sky_distance: f64,
    pub triangles: usize,
    /// Nearest and farthest finite captured depth over all faces (None: all sky).
    pub depth_range: Option<[f64; 2]>,
    pub faces: Vec<FaceSummary>,
    /// Rays traced to capture the faces (pixel samples and corner rays).
    pub rays: u64,
    /// SHA-256 (hex) of every other file of the asset (filled in by [`write_asset`]).
    pub files: BTreeMap<String, String>,
}

impl Manifest {
    pub(crate) const FORMAT: &str = "facade-asset";
    /// 2: `settings` replaced the capture and mesh fields; `bake_seconds` was removed.
    pub(crate) const VERSION: u32 = 2;

    /// The manifest of an asset made with `settings`, `faces` in cube-map order.
    pub(crate) fn new(
        settings: &FacadeSettings,
        sky_distance: f64,
        depth_range: Option<[f64; 2]>,
        faces: Vec<FaceSummary>,
        rays: u64,
    ) -> Manifest {
        Manifest {
            format: Manifest::FORMAT.into(),
            version: Manifest::VERSION,
            settings: *settings,
            sky_distance,
            triangles: faces.iter().map(|f| f.triangles).sum(),
            depth_range,
            faces,
            rays,
            files: BTreeMap::new(),
        }
    }
}

pub(crate) fn sha256_hex(bytes: &[u8]) -> String {
    let digest = Sha256::digest(bytes);
    let mut s = String::with_capacity(64);
    for b in digest {
        let _ = write!(s, "{b:02x}");
    }
    s
}

/// Everything needed to write an asset.
pub(crate) struct AssetContent<'a> {
    pub captures: &'a [FaceCapture],
    pub meshes: &'a [FaceMesh],
    pub manifest: Manifest,
}

/// Writes the asset to `dir` (replacing an older one there) through a temporary sibling.
pub(crate) fn write_asset(dir: &Path, content: AssetContent) -> Result<Manifest, AssetError> {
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
    std::fs::create_dir_all(parent).io(IoOp::Create, parent)?;
    let tmp = parent.join(format!(".{name}.tmp-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&tmp);
    std::fs::create_dir_all(&tmp).io(IoOp::Create, &tmp)?;
    let result = (|| -> Result<Manifest, AssetError> {
        let res = manifest.settings.capture.resolution;
        let square = Window::square;
        for c in captures {
            let p = tmp.join(face_image_name(c.face));
            exr_io::write_rgbaz(&p, square(res), &c.rgba, &c.z).io(IoOp::Write, &p)?;
            let p = tmp.join(corners_name(c.face));
            exr_io::write(
                &p,
                square(res + 1),
                vec![OutChannel {
                    name: "Z".into(),
                    samples: ChannelSamples::F32(c.corners.clone()),
                }],
            )
            .io(IoOp::Write, &p)?;
        }
        let at = manifest.settings.capture.at;
        write_file(&tmp.join("facade.mesh"), &write_binary(at, res, meshes))?;
        write_file(&tmp.join("facade.usda"), text::usda(at, meshes).as_bytes())?;
        write_file(&tmp.join("facade.obj"), text::obj(at, meshes).as_bytes())?;
        manifest.files.clear();
        let mut names: Vec<String> = std::fs::read_dir(&tmp)
            .io(IoOp::List, &tmp)?
            .filter_map(|e| e.ok())
            .map(|e| e.file_name().to_string_lossy().into_owned())
            .collect();
        names.sort();
        for n in names {
            let p = tmp.join(&n);
            let bytes = crate::fsread::read(&p).io(IoOp::Read, &p)?;
            manifest.files.insert(n, sha256_hex(&bytes));
        }
        let json = serde_json::to_string_pretty(&manifest).expect("a manifest serialises");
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
    // Swap in: move any old asset aside, rename the new one, then delete the old. If the
    // new one can't take its place, the old one goes back: a failed bake loses nothing.
    let old = parent.join(format!(".{name}.old-{}", std::process::id()));
    let had_old = dir.exists();
    if had_old {
        std::fs::rename(dir, &old).io(IoOp::Rename, dir)?;
    }
    if let Err(e) = std::fs::rename(&tmp, dir) {
        if had_old {
            let _ = std::fs::rename(&old, dir);
        }
        let _ = std::fs::remove_dir_all(&tmp);
        return Err(IoError::new(IoOp::Rename, dir, e).into());
    }
    let _ = std::fs::remove_dir_all(&old);
    Ok(manifest)
}

fn write_file(path: &Path, bytes: &[u8]) -> Result<(), AssetError> {
    Ok(write_bytes_atomically(path, bytes).io(IoOp::Write, path)?)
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
pub fn read_asset(dir: &Path) -> Result<FacadeAsset, AssetError> {
    let mpath = dir.join(MANIFEST);
    let text = crate::fsread::read_to_string(&mpath).io(IoOp::Read, &mpath)?;
    let malformed = |e: serde_json::Error| AssetError::Manifest {
        loc: FileLoc::new(&mpath, e.line() as u64, e.column() as u64),
        source: e,
    };
    // The format and version first, so an older asset is named as such.
    #[derive(Deserialize)]
    struct Header {
        format: String,
        version: u32,
    }
    let header: Header = serde_json::from_str(&text).map_err(malformed)?;
    if header.format != Manifest::FORMAT {
        return Err(AssetError::NotAnAsset {
            path: mpath,
            found: header.format,
        });
    }
    if header.version != Manifest::VERSION {
        return Err(AssetError::Version {
            path: mpath,
            found: header.version,
            expected: Manifest::VERSION,
        });
    }
    let manifest: Manifest = serde_json::from_str(&text).map_err(malformed)?;
    for (name, hash) in &manifest.files {
        // One plain name: `../x` or `/x` would have the check read outside the asset.
        let mut parts = Path::new(name).components();
        if !matches!(
            (parts.next(), parts.next()),
            (Some(std::path::Component::Normal(n)), None) if n == name.as_str()
        ) {
            return Err(AssetError::OutsideFile {
                path: mpath,
                name: name.clone(),
            });
        }
        let p = dir.join(name);
        let bytes = crate::fsread::read(&p).io(IoOp::Read, &p)?;
        if &sha256_hex(&bytes) != hash {
            return Err(AssetError::Corrupt { path: p });
        }
    }
    let (at, resolution, meshes) = read_binary(&dir.join("facade.mesh"))?;
    let mut radiance = Vec::new();
    for face in Face::ALL {
        let path = dir.join(face_image_name(face));
        let img = exr_io::read(&path).map_err(|source| AssetError::Image {
            path: path.clone(),
            source,
        })?;
        if img.width != resolution as usize || img.height != resolution as usize {
            return Err(AssetError::FaceSize {
                path,
                expected: resolution,
                width: img.width,
                height: img.height,
            });
        }
        let channel = |channel: &'static str| {
            img.channel(channel)
                .ok_or_else(|| AssetError::MissingChannel {
                    path: path.clone(),
                    channel,
                })
        };
        let (r, g, b) = (channel("R")?, channel("G")?, channel("B")?);
        radiance.push(
            (0..img.width * img.height)
                .map(|i| Vec3::new(r[i], g[i], b[i]))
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

#[cfg(test)]
mod tests {
    use super::*;

    fn manifest_dir(name: &str, json: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("facade-asset-{name}-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(dir.join(MANIFEST), json).unwrap();
        dir
    }

    #[test]
    fn only_this_manifest_version_is_read() {
        let old = manifest_dir(
            "v1",
            r#"{ "format": "facade-asset", "version": 1, "bake_seconds": 2.5 }"#,
        );
        match read_asset(&old) {
            Err(AssetError::Version {
                found: 1,
                expected: Manifest::VERSION,
                ..
            }) => {}
            other => panic!("expected a version error, got {:?}", other.err()),
        }
        let other = manifest_dir("other", r#"{ "format": "something", "version": 2 }"#);
        assert!(matches!(
            read_asset(&other),
            Err(AssetError::NotAnAsset { .. })
        ));
        let missing = std::env::temp_dir().join("facade-asset-none-here");
        let e = read_asset(&missing).err().unwrap();
        assert!(
            matches!(&e, AssetError::Io(io) if io.op == IoOp::Read),
            "{e}"
        );
        assert_eq!(e.culprit(), Culprit::Input);
        for d in [old, other] {
            let _ = std::fs::remove_dir_all(d);
        }
    }

    #[test]
    fn a_manifest_may_list_only_files_of_the_asset_folder() {
        use crate::settings::{CaptureSettings, Discontinuity, MaxDepth, MeshMode, MeshSettings};
        let settings = FacadeSettings {
            capture: CaptureSettings {
                at: DVec3::ZERO,
                resolution: 2,
                tiles: 1,
                spp: crate::settings::Spp::MIN,
                seed: 0,
                max_depth: MaxDepth::Unbounded,
            },
            mesh: MeshSettings {
                mode: MeshMode::Uniform { grid: 1 },
                discontinuity: Discontinuity::Keep,
                sky_distance: None,
            },
        };
        // Otherwise checking the hashes reads wherever a name points (a device, /proc).
        for name in [
            "../manifest.json",
            "/etc/hostname",
            "a/b",
            "./a",
            "..",
            "a/",
        ] {
            let mut m = Manifest::new(&settings, 10.0, None, Vec::new(), 0);
            m.files.insert(name.to_string(), "00".into());
            let dir = manifest_dir("outside", &serde_json::to_string(&m).unwrap());
            match read_asset(&dir) {
                Err(AssetError::OutsideFile { name: n, .. }) => assert_eq!(n, name),
                other => panic!("{name}: expected OutsideFile, got {:?}", other.err()),
            }
            let _ = std::fs::remove_dir_all(dir);
        }
    }
}
