//! Entry points for the fuzz targets in `fuzz/` and for the regression tests that replay
//! what they found (`tests/fuzz_regressions.rs`): one function per loader, taking raw
//! bytes and calling the real loader on them. Each must return, whatever the bytes;
//! errors are the expected outcome, a panic is a bug. Not part of the library's API.
//!
//! Loaders that read a path get the bytes written to a scratch file first. Paths a
//! scene or a sequence names resolve in a fixture folder made once per process, which
//! holds small valid inputs under fixed names, so that a mutated scene still reaches the
//! OBJ, EXR and asset readers:
//!
//! - `mesh.obj`: a quad; `env.exr`: a 4 x 2 RGB environment map;
//! - `facade/`: a Facade asset of 2 x 2 faces;
//! - `set.yaml`, `cornell.yaml`, `street.yaml`: one small set under the names the
//!   example sequences use.
//!
//! Everything is written under `$TMPDIR/facade-fuzz-<pid>/`, a folder per thread for the
//! scratch files, so that tests calling these functions in parallel don't collide.

use crate::asset::{self, AssetContent, FaceCapture, FaceMesh, FaceSummary, Manifest};
use crate::cache::{Cache, EntryManifest, Verification};
use crate::cubemap::Face;
use crate::exec::runner::{self, TaskSpec};
use crate::exr_io::{self, ChannelSamples, OutChannel, Window};
use crate::hash::{ContentHash, TaskKey};
use crate::scene::Scene;
use crate::settings::{
    CaptureSettings, Discontinuity, FacadeSettings, MaxDepth, MeshMode, MeshSettings, Spp,
};
use glam::DVec3;
use std::cell::OnceCell;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;
use std::sync::atomic::{AtomicUsize, Ordering};

/// A fuzz target: the loader run on the bytes; whether it accepted them.
pub type Target = fn(&[u8]) -> bool;

/// The fuzz targets by name (the names of `fuzz/fuzz_targets/*.rs`, of their corpus
/// folders and of the folders of `tests/data/fuzz/`).
pub const TARGETS: &[(&str, Target)] = &[
    ("scene_yaml", scene_yaml),
    ("sequence_yaml", sequence_yaml),
    ("obj", obj),
    ("exr", exr),
    ("facade_mesh", facade_mesh),
    ("asset", asset),
    ("entry_manifest", entry_manifest),
    ("task_spec", task_spec),
    ("stored_scene", stored_scene),
];

/// A scene file (`scene::load_str`), named `fuzz.yaml` in the fixture folder.
pub fn scene_yaml(data: &[u8]) -> bool {
    let Ok(text) = std::str::from_utf8(data) else {
        return false;
    };
    crate::scene::load_str(text, &fixture().join("fuzz.yaml")).is_ok()
}

/// A sequence file (`sequence::load_str`), named `fuzz-sequence.yaml` in the fixture
/// folder (whose `set.yaml`, `cornell.yaml` and `street.yaml` it may name as its set).
pub fn sequence_yaml(data: &[u8]) -> bool {
    let Ok(text) = std::str::from_utf8(data) else {
        return false;
    };
    crate::sequence::load_str(
        text,
        &fixture().join("fuzz-sequence.yaml"),
        &crate::sequence::Overrides::default(),
    )
    .is_ok()
}

/// An OBJ file, through the scene loader (which reads it and resolves its triangles).
pub fn obj(data: &[u8]) -> bool {
    let dir = scratch();
    if std::fs::write(dir.join("fuzz.obj"), data).is_err() {
        return false;
    }
    let yaml = "materials: { m: { diffuse: [0.5, 0.5, 0.5] } }\n\
                objects: [{ shape: obj, file: fuzz.obj, material: m }]\n";
    crate::scene::load_str(yaml, &dir.join("obj-scene.yaml")).is_ok()
}

/// An OpenEXR file (`exr_io::read`), and its R, G, B as an environment map reads them.
pub fn exr(data: &[u8]) -> bool {
    let file = scratch().join("fuzz.exr");
    if std::fs::write(&file, data).is_err() {
        return false;
    }
    match exr_io::read(&file) {
        Ok(image) => {
            let _ = image.rgb();
            let _ = image.channel("Z");
            true
        }
        Err(_) => false,
    }
}

/// `facade.mesh`, the binary face meshes (`asset::read_binary`).
pub fn facade_mesh(data: &[u8]) -> bool {
    let file = scratch().join("facade.mesh");
    if std::fs::write(&file, data).is_err() {
        return false;
    }
    asset::read_binary(&file).is_ok()
}

/// Separates the files of an [`asset`] input: each file is this, its name, a newline and
/// its bytes.
pub const ASSET_FILE_SEPARATOR: &[u8] = b"\n--facade-fuzz-file: ";

/// A Facade asset directory (`asset::read_asset`), packed as [`pack_asset`] writes it.
/// The SHA-256 in the packed `manifest.json` of each packed file is replaced by that
/// file's (in place, the rest of the text untouched), so that a mutated file reaches its
/// reader instead of stopping at the hash check.
pub fn asset(data: &[u8]) -> bool {
    let dir = scratch().join("asset");
    let _ = std::fs::remove_dir_all(&dir);
    if std::fs::create_dir_all(&dir).is_err() {
        return false;
    }
    let files = unpack_asset(data);
    for (name, bytes) in &files {
        let bytes = if *name == "manifest.json" {
            fix_manifest_hashes(bytes, &files)
        } else {
            bytes.to_vec()
        };
        if std::fs::write(dir.join(name), bytes).is_err() {
            return false;
        }
    }
    asset::read_asset(&dir).is_ok()
}

/// A cache entry's `manifest.json`, given as the JSON the cache seals ([`seal`]):
/// parsed, its digest and its JSON round trip checked, then sealed into an entry of a
/// cache and verified (`Cache::verify`; the outputs it names are missing). Accepted: the
/// cache read it (and found only its outputs wanting).
pub fn entry_manifest(data: &[u8]) -> bool {
    let parsed = serde_json::from_slice::<EntryManifest>(data);
    if let Ok(m) = &parsed {
        let _ = m.outputs_digest();
        let json = serde_json::to_vec(m).expect("a parsed entry manifest serialises");
        let again: EntryManifest =
            serde_json::from_slice(&json).expect("a written entry manifest reads back");
        assert_eq!(
            serde_json::to_value(&again).unwrap(),
            serde_json::to_value(m).unwrap(),
            "an entry manifest changed in a write and read"
        );
    }
    // `Cache::verify` reads `out/<name>` for each output a manifest names without
    // checking that the name stays inside the entry: only manifests whose names do are
    // verified here, so that the fuzzer never reads files elsewhere on the machine.
    let key = parsed.as_ref().map_or(TaskKey([0; 32]), |m| m.key);
    if parsed
        .as_ref()
        .is_ok_and(|m| !m.outputs.keys().all(|n| is_relative_inside(n)))
    {
        return true;
    }
    let Some(sealed) = seal(data) else {
        return false;
    };
    let cache = scratch_cache();
    let dir = cache.entry_dir(&key);
    let _ = std::fs::remove_dir_all(&dir);
    let mut read = false;
    if std::fs::create_dir_all(dir.join("out")).is_ok()
        && std::fs::write(dir.join("manifest.json"), sealed).is_ok()
    {
        read = match cache.verify(&key) {
            Verification::Verified(_) => true,
            Verification::Corrupt(why) => !why.starts_with("its manifest"),
            _ => false,
        };
    }
    let _ = std::fs::remove_dir_all(&dir);
    assert!(
        read || parsed.is_err(),
        "the cache refused a manifest that parses"
    );
    read
}

/// A task spec (`specs/<key>.json`: `exec::runner::TaskSpec`, with its parameters read
/// by kind), given as the JSON the cache seals ([`seal`]): parsed, its keys computed and
/// its JSON round trip checked, then sealed into a cache under the key it names and read
/// (`Cache::read_spec`), which must take what parses. Accepted: the cache read it.
pub fn task_spec(data: &[u8]) -> bool {
    let parsed = serde_json::from_slice::<TaskSpec>(data);
    if let Ok(spec) = &parsed {
        let _ = spec.key_input.key();
        let _ = runner::content_key(&spec.key_input, &[]);
        let json = serde_json::to_vec(spec).expect("a parsed task spec serialises");
        let again: TaskSpec =
            serde_json::from_slice(&json).expect("a written task spec reads back");
        assert_eq!(again.key_input, spec.key_input, "a key input changed");
        assert_eq!(
            again.key_input.key(),
            spec.key_input.key(),
            "a key changed in a write and read"
        );
        assert_eq!(
            serde_json::to_value(&again).unwrap(),
            serde_json::to_value(spec).unwrap(),
            "a task spec changed in a write and read"
        );
    }
    let key = serde_json::from_slice::<serde_json::Value>(data)
        .ok()
        .and_then(|v| serde_json::from_value::<TaskKey>(v.get("key")?.clone()).ok())
        .unwrap_or(TaskKey([0; 32]));
    let Some(sealed) = seal(data) else {
        return false;
    };
    let cache = scratch_cache();
    let path = cache
        .root()
        .join("specs")
        .join(format!("{}.json", key.hex()));
    if std::fs::write(&path, sealed).is_err() {
        return false;
    }
    let read = cache.read_spec::<TaskSpec>(&key);
    let _ = std::fs::remove_file(&path);
    assert!(
        read.is_ok() || parsed.is_err(),
        "the cache refused a spec that parses: {}",
        read.err().map(|e| e.to_string()).unwrap_or_default()
    );
    read.is_ok()
}

/// How the cache writes its JSON files (`cache::sealed_json`): the body, pretty JSON
/// ending in `\n}`, with a last field holding the SHA-256 of the body. The targets seal
/// their input as the cache would, so that a mutated manifest or spec reaches the parser
/// behind the checksum; should the cache seal otherwise, its reads of the seed corpus
/// fail (tests/fuzz_regressions.rs), which says to change this too.
fn seal(body: &[u8]) -> Option<Vec<u8>> {
    let open = body.strip_suffix(b"\n}")?;
    let mut out = open.to_vec();
    out.extend_from_slice(b",\n  \"sha256\": \"");
    out.extend_from_slice(ContentHash(crate::hash::sha256(body)).hex().as_bytes());
    out.extend_from_slice(b"\"\n}");
    Some(out)
}

/// A stored scene (`scenes/<hash>.scene`, read by `Cache::scene`): first under a name it
/// does not match, then, if it decodes, under its own content hash, where it reads back
/// as a scene whose indices are in range (the renderer indexes with them unchecked) or
/// not at all.
/// Accepted: it reads back under its own hash.
pub fn stored_scene(data: &[u8]) -> bool {
    let cache = scratch_cache();
    let scenes = cache.root().join("scenes");
    let _ = std::fs::create_dir_all(&scenes);
    let path = |h: &ContentHash| scenes.join(format!("{}.scene", h.hex()));
    let any = ContentHash([0; 32]);
    if std::fs::write(path(&any), data).is_err() {
        return false;
    }
    let _ = cache.scene(&any);
    let _ = std::fs::remove_file(path(&any));
    let Some(body) = data.strip_prefix(b"facade-scene-v3\n".as_slice()) else {
        return false;
    };
    let Ok(decoded) = postcard::from_bytes::<Scene>(body) else {
        return false;
    };
    let own = decoded.content_hash();
    if std::fs::write(path(&own), data).is_err() {
        return false;
    }
    let read = cache.scene(&own);
    let _ = std::fs::remove_file(path(&own));
    let Ok(scene) = read else {
        return false;
    };
    for m in &scene.meshes {
        assert!(
            m.triangles
                .iter()
                .flatten()
                .all(|&i| (i as usize) < m.positions.len()),
            "a stored scene was read with a triangle index out of range"
        );
        assert!(
            m.material
                .is_none_or(|i| (i as usize) < scene.materials.len()),
            "a stored scene was read with a material index out of range"
        );
        assert!(
            [m.normals.len(), m.uvs.len()]
                .iter()
                .all(|&n| n == 0 || n == m.positions.len()),
            "a stored scene was read with per-vertex data of the wrong length"
        );
    }
    for mat in &scene.materials {
        assert!(
            [mat.albedo_texture, mat.opacity]
                .iter()
                .flatten()
                .all(|&i| (i as usize) < scene.textures.len()),
            "a stored scene was read with a texture index out of range"
        );
    }
    for t in &scene.textures {
        let texels = match &t.texels {
            crate::scene::Texels::Rgb(v) => v.len(),
            crate::scene::Texels::Scalar(v) => v.len(),
        };
        assert!(
            t.width as usize * t.height as usize == texels,
            "a stored scene was read with a texture of the wrong size"
        );
    }
    if let Some(crate::scene::Environment::Map(e)) = &scene.environment {
        assert!(
            e.width > 0 && e.height > 0 && e.width.checked_mul(e.height) == Some(e.texels.len()),
            "a stored scene was read with an environment map of the wrong size"
        );
    }
    true
}

/// Packs an asset directory as an [`asset`] input (its regular files, sorted by name).
pub fn pack_asset(dir: &Path) -> std::io::Result<Vec<u8>> {
    let mut names: Vec<String> = std::fs::read_dir(dir)?
        .filter_map(|e| e.ok())
        .filter(|e| e.file_type().is_ok_and(|t| t.is_file()))
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| is_plain_name(n))
        .collect();
    names.sort();
    let mut out = Vec::new();
    for n in names {
        out.extend_from_slice(ASSET_FILE_SEPARATOR);
        out.extend_from_slice(n.as_bytes());
        out.push(b'\n');
        out.extend_from_slice(&std::fs::read(dir.join(&n))?);
    }
    Ok(out)
}

/// The content hash of a scene (what task keys and stored scenes are named by), for
/// tests/properties.rs.
pub fn scene_content_hash(scene: &Scene) -> ContentHash {
    scene.content_hash()
}

/// `scene` stored in a scratch cache and read back (`Cache::put_scene`, `Cache::scene`),
/// for tests/properties.rs.
pub fn store_and_read_scene(scene: &Scene) -> Result<Scene, String> {
    let cache = scratch_cache();
    let hash = cache.put_scene(scene).map_err(|e| e.to_string())?;
    let read = cache.scene(&hash).map_err(|e| e.to_string());
    cache.remove_scene(&hash);
    read
}

/// The packed files of an [`asset`] input with usable names (a plain file name; others
/// are skipped, so nothing is written outside the scratch folder).
fn unpack_asset(data: &[u8]) -> Vec<(String, &[u8])> {
    let mut out: Vec<(String, &[u8])> = Vec::new();
    for chunk in split(data, ASSET_FILE_SEPARATOR).skip(1) {
        let (name, bytes) = match chunk.iter().position(|&b| b == b'\n') {
            Some(i) => (&chunk[..i], &chunk[i + 1..]),
            None => (chunk, &[][..]),
        };
        let Ok(name) = std::str::from_utf8(name) else {
            continue;
        };
        if is_plain_name(name) && !out.iter().any(|(n, _)| n == name) {
            out.push((name.to_string(), bytes));
        }
    }
    out
}

/// `data` split at every `sep` (the part before the first one included).
fn split<'a>(data: &'a [u8], sep: &'a [u8]) -> impl Iterator<Item = &'a [u8]> + 'a {
    let mut rest = Some(data);
    std::iter::from_fn(move || {
        let r = rest?;
        match r.windows(sep.len()).position(|w| w == sep) {
            Some(i) => {
                rest = Some(&r[i + sep.len()..]);
                Some(&r[..i])
            }
            None => {
                rest = None;
                Some(r)
            }
        }
    })
}

/// The manifest's text with the hash it gives each packed file replaced by the file's.
fn fix_manifest_hashes(manifest: &[u8], files: &[(String, &[u8])]) -> Vec<u8> {
    let Ok(mut text) = String::from_utf8(manifest.to_vec()) else {
        return manifest.to_vec();
    };
    let Ok(value) = serde_json::from_str::<serde_json::Value>(&text) else {
        return manifest.to_vec();
    };
    let Some(listed) = value.get("files").and_then(|f| f.as_object()) else {
        return manifest.to_vec();
    };
    for (name, old) in listed {
        let (Some(old), Some((_, bytes))) = (old.as_str(), files.iter().find(|(n, _)| n == name))
        else {
            continue;
        };
        if old.is_empty() {
            continue;
        }
        let quoted = format!("\"{old}\"");
        if let Some(at) = text.find(&quoted) {
            text.replace_range(
                at..at + quoted.len(),
                &format!("\"{}\"", asset::sha256_hex(bytes)),
            );
        }
    }
    text.into_bytes()
}

/// A file name of at most 64 bytes of letters, digits, `.`, `_` and `-`, not `.` or `..`.
fn is_plain_name(name: &str) -> bool {
    !name.is_empty()
        && name.len() <= 64
        && name != "."
        && name != ".."
        && name
            .bytes()
            .all(|b| b.is_ascii_alphanumeric() || b == b'.' || b == b'_' || b == b'-')
}

/// A relative path that names something inside the folder it is joined to.
fn is_relative_inside(name: &str) -> bool {
    !name.is_empty()
        && Path::new(name)
            .components()
            .all(|c| matches!(c, std::path::Component::Normal(_)))
}

/// `$TMPDIR/facade-fuzz-<pid>/`: made (empty) once per process. Those of processes that
/// are gone are removed first (nothing else does: libFuzzer exits without unwinding, and
/// the tests share theirs until the process ends).
fn root() -> &'static Path {
    static ROOT: OnceLock<PathBuf> = OnceLock::new();
    ROOT.get_or_init(|| {
        let tmp = std::env::temp_dir();
        for e in std::fs::read_dir(&tmp).into_iter().flatten().flatten() {
            let name = e.file_name().to_string_lossy().into_owned();
            if let Some(pid) = name
                .strip_prefix("facade-fuzz-")
                .and_then(|p| p.parse::<u32>().ok())
                && !Path::new(&format!("/proc/{pid}")).exists()
            {
                let _ = std::fs::remove_dir_all(e.path());
            }
        }
        let dir = tmp.join(format!("facade-fuzz-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).expect("the fuzz scratch folder can be made");
        dir
    })
}

/// This thread's scratch folder.
fn scratch() -> PathBuf {
    static NEXT: AtomicUsize = AtomicUsize::new(0);
    thread_local! {
        static DIR: OnceCell<PathBuf> = const { OnceCell::new() };
    }
    DIR.with(|d| {
        d.get_or_init(|| {
            let dir = root().join(format!("thread-{}", NEXT.fetch_add(1, Ordering::Relaxed)));
            std::fs::create_dir_all(&dir).expect("a scratch folder can be made");
            dir
        })
        .clone()
    })
}

/// A cache in this thread's scratch folder.
fn scratch_cache() -> Cache {
    thread_local! {
        static CACHE: OnceCell<Cache> = const { OnceCell::new() };
    }
    CACHE.with(|c| {
        c.get_or_init(|| Cache::open(&scratch().join("cache")).expect("a scratch cache opens"))
            .clone()
    })
}

/// The fixture folder (see the module's comment), made once per process.
fn fixture() -> &'static Path {
    static FIXTURE: OnceLock<PathBuf> = OnceLock::new();
    FIXTURE.get_or_init(|| {
        let dir = root().join("fixture");
        make_fixture(&dir).expect("the fuzz fixture can be written");
        dir
    })
}

const FIXTURE_OBJ: &str = "# a unit quad\nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf 1 2 3 4\n";

const FIXTURE_SET: &str = "\
materials:
  grey: { diffuse: [0.6, 0.6, 0.6] }
objects:
  - { name: floor, shape: rectangle, material: grey, transform: { scale: 4, rotate: { axis: [1, 0, 0], degrees: -90 } } }
  - { name: box, shape: cube, material: grey, transform: { scale: 0.5, translate: [0, 0.5, -2] } }
  - { name: lamp, shape: rectangle, emission: [5, 5, 5], transform: { scale: 0.5, rotate: { axis: [1, 0, 0], degrees: 90 }, translate: [0, 3, -2] } }
environment: { constant: [0.1, 0.1, 0.2] }
";

fn make_fixture(dir: &Path) -> std::io::Result<()> {
    std::fs::create_dir_all(dir)?;
    std::fs::write(dir.join("mesh.obj"), FIXTURE_OBJ)?;
    for name in ["set.yaml", "cornell.yaml", "street.yaml"] {
        std::fs::write(dir.join(name), FIXTURE_SET)?;
    }
    let env: Vec<f32> = (0..8).map(|i| 0.25 + i as f32 * 0.125).collect();
    let channel = |name: &str| OutChannel {
        name: name.into(),
        samples: ChannelSamples::F32(env.clone()),
    };
    exr_io::write(
        &dir.join("env.exr"),
        Window {
            x: 0,
            y: 0,
            width: 4,
            height: 2,
            full_width: 4,
            full_height: 2,
        },
        vec![channel("R"), channel("G"), channel("B")],
    )?;
    write_fixture_asset(&dir.join("facade")).map_err(std::io::Error::other)
}

/// A Facade of 2 x 2 faces, each meshed as one quad one unit from the capture point.
fn write_fixture_asset(dir: &Path) -> Result<(), asset::AssetError> {
    const R: u32 = 2;
    let settings = FacadeSettings {
        capture: CaptureSettings {
            at: DVec3::new(0.0, 1.0, 0.0),
            resolution: R,
            tiles: 1,
            spp: Spp::MIN,
            seed: 0,
            max_depth: MaxDepth::Unbounded,
        },
        mesh: MeshSettings {
            mode: MeshMode::Uniform { grid: 1 },
            discontinuity: Discontinuity::Keep,
            sky_distance: None,
        },
    };
    let captures: Vec<FaceCapture> = Face::ALL
        .iter()
        .map(|&face| FaceCapture {
            face,
            resolution: R,
            rgba: vec![[0.5, 0.4, 0.3, 1.0]; (R * R) as usize],
            z: vec![1.0; (R * R) as usize],
            corners: vec![1.0; ((R + 1) * (R + 1)) as usize],
        })
        .collect();
    let meshes: Vec<FaceMesh> = Face::ALL
        .iter()
        .map(|&face| {
            let (forward, up, right) = face.frame();
            let corner = |u: f64, v: f64| {
                (forward + right * (2.0 * u - 1.0) - up * (2.0 * v - 1.0)).as_vec3()
            };
            FaceMesh {
                face,
                positions: vec![
                    corner(0.0, 0.0),
                    corner(1.0, 0.0),
                    corner(1.0, 1.0),
                    corner(0.0, 1.0),
                ],
                uvs: vec![[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]],
                triangles: vec![[0, 2, 1], [0, 3, 2]],
            }
        })
        .collect();
    let faces = meshes
        .iter()
        .map(|m| FaceSummary {
            face: m.face,
            vertices: m.positions.len(),
            triangles: m.triangles.len(),
            discontinuities: 0,
            max_depth_error: 0.0,
            mean_depth_error: 0.0,
            uncovered: 0.0,
        })
        .collect();
    let manifest = Manifest::new(&settings, 10.0, Some([1.0, 1.0]), faces, 0);
    asset::write_asset(
        dir,
        AssetContent {
            captures: &captures,
            meshes: &meshes,
            manifest,
        },
    )?;
    Ok(())
}
