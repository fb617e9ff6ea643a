//! Round trips of the parsers and formats, as properties over random values (proptest):
//! settings from their written form, the binary face mesh, OpenEXR, digests in hex, the
//! stored scene, and scene YAML, whose content hash must not depend on how the file is
//! written (what keeps task keys, and so the cache, stable under reformatting).

use facade::asset::{FaceMesh, read_binary, write_binary};
use facade::cubemap::Face;
use facade::exr_io::{self, ChannelSamples, OutChannel, Window};
use facade::hash::{ContentHash, FileHash, TaskKey};
use facade::settings::{
    CaptureSettings, Discontinuity, FacadeSettings, MaxDepth, MeshMode, MeshSettings, Spp,
};
use glam::{DVec3, Vec3};
use proptest::prelude::*;
use std::fmt::Write as _;

fn config() -> ProptestConfig {
    ProptestConfig {
        failure_persistence: None,
        ..ProptestConfig::with_cases(64)
    }
}

// --- settings ----------------------------------------------------------------------

fn mesh_mode() -> impl Strategy<Value = MeshMode> {
    prop_oneof![
        (1u32..).prop_map(|grid| MeshMode::Uniform { grid }),
        any::<f64>()
            .prop_filter("a positive finite tolerance", |t| t.is_finite() && *t > 0.0)
            .prop_map(|tolerance| MeshMode::Adaptive { tolerance }),
    ]
}

fn max_depth() -> impl Strategy<Value = MaxDepth> {
    prop_oneof![
        Just(MaxDepth::Unbounded),
        (1u32..).prop_map(|n| MaxDepth::Segments(n.try_into().unwrap())),
    ]
}

fn discontinuity() -> impl Strategy<Value = Discontinuity> {
    prop_oneof![Just(Discontinuity::Keep), Just(Discontinuity::Cut)]
}

fn spp() -> impl Strategy<Value = Spp> {
    (1u32..).prop_map(|n| Spp::new(n).unwrap())
}

fn finite() -> impl Strategy<Value = f64> {
    any::<f64>().prop_filter("finite", |v| v.is_finite())
}

fn facade_settings() -> impl Strategy<Value = FacadeSettings> {
    (
        [finite(), finite(), finite()],
        any::<u32>(),
        any::<u32>(),
        spp(),
        any::<u64>(),
        max_depth(),
        mesh_mode(),
        discontinuity(),
        proptest::option::of(finite()),
    )
        .prop_map(
            |(at, resolution, tiles, spp, seed, max_depth, mode, discontinuity, sky)| {
                FacadeSettings {
                    capture: CaptureSettings {
                        at: DVec3::from_array(at),
                        resolution,
                        tiles,
                        spp,
                        seed,
                        max_depth,
                    },
                    mesh: MeshSettings {
                        mode,
                        discontinuity,
                        sky_distance: sky,
                    },
                }
            },
        )
}

proptest! {
    #![proptest_config(config())]

    #[test]
    fn mesh_modes_read_back_from_their_written_form(m in mesh_mode()) {
        let written = m.to_string();
        prop_assert_eq!(written.parse::<MeshMode>().unwrap(), m, "{}", written);
        let json = serde_json::to_string(&m).unwrap();
        prop_assert_eq!(serde_json::from_str::<MeshMode>(&json).unwrap(), m);
    }

    #[test]
    fn a_parsed_mesh_mode_is_written_in_a_form_that_reads_back_the_same(
        s in "(uniform|adaptive|grid)?:?[-+]?[0-9]{0,12}(\\.[0-9]{0,6})?(e[-+]?[0-9]{1,3})?"
    ) {
        if let Ok(m) = s.parse::<MeshMode>() {
            prop_assert_eq!(m.to_string().parse::<MeshMode>().unwrap(), m);
        }
    }

    #[test]
    fn max_depths_and_spp_read_back_from_their_written_form(d in max_depth(), n in spp()) {
        prop_assert_eq!(d.to_string().parse::<MaxDepth>().unwrap(), d);
        let json = serde_json::to_string(&d).unwrap();
        prop_assert_eq!(serde_json::from_str::<MaxDepth>(&json).unwrap(), d);
        prop_assert_eq!(n.to_string().parse::<Spp>().unwrap(), n);
    }

    #[test]
    fn discontinuities_read_back_from_their_written_form(d in discontinuity()) {
        use clap::ValueEnum;
        prop_assert_eq!(Discontinuity::from_str(&d.to_string(), false).unwrap(), d);
        let json = serde_json::to_string(&d).unwrap();
        prop_assert_eq!(json.trim_matches('"'), d.to_string());
        prop_assert_eq!(serde_json::from_str::<Discontinuity>(&json).unwrap(), d);
    }

    /// What manifests and task specs hold: every field, bit for bit.
    #[test]
    fn facade_settings_read_back_from_json(s in facade_settings()) {
        let json = serde_json::to_string(&s).unwrap();
        let back: FacadeSettings = serde_json::from_str(&json).unwrap();
        prop_assert_eq!(back, s);
        prop_assert_eq!(
            back.capture.at.to_array().map(f64::to_bits),
            s.capture.at.to_array().map(f64::to_bits)
        );
    }
}

// --- digests -------------------------------------------------------------------------

proptest! {
    #![proptest_config(config())]

    #[test]
    fn digests_read_back_from_their_hex(bytes in any::<[u8; 32]>()) {
        let k = TaskKey(bytes);
        let hex = k.hex();
        prop_assert_eq!(hex.len(), 64);
        prop_assert!(hex.bytes().all(|b| b.is_ascii_digit() || (b'a'..=b'f').contains(&b)));
        prop_assert_eq!(k.to_string(), hex.clone());
        let json = serde_json::to_string(&k).unwrap();
        prop_assert_eq!(&json, &format!("\"{hex}\""));
        prop_assert_eq!(serde_json::from_str::<TaskKey>(&json).unwrap(), k);
        // Upper-case digits name the same digest.
        let upper = format!("\"{}\"", hex.to_uppercase());
        prop_assert_eq!(serde_json::from_str::<TaskKey>(&upper).unwrap(), k);
        let c = ContentHash(bytes);
        prop_assert_eq!(serde_json::from_str::<ContentHash>(&serde_json::to_string(&c).unwrap()).unwrap(), c);
        let f = FileHash(bytes);
        prop_assert_eq!(serde_json::from_str::<FileHash>(&serde_json::to_string(&f).unwrap()).unwrap(), f);
    }

    #[test]
    fn only_64_hex_digits_are_a_digest(s in "[0-9a-fA-Fg-z ]{0,70}") {
        let parsed = serde_json::from_value::<TaskKey>(serde_json::Value::String(s.clone()));
        let valid = s.len() == 64 && s.bytes().all(|b| b.is_ascii_hexdigit());
        prop_assert_eq!(parsed.is_ok(), valid, "{}", s);
        if let Ok(k) = parsed {
            prop_assert_eq!(k.hex(), s.to_lowercase());
        }
    }
}

// --- the binary face mesh (facade.mesh) ------------------------------------------------

fn face() -> impl Strategy<Value = Face> {
    (0usize..6).prop_map(|i| Face::ALL[i])
}

fn face_mesh() -> impl Strategy<Value = FaceMesh> {
    let finite32 = any::<f32>().prop_filter("finite", |v| v.is_finite());
    (
        face(),
        prop::collection::vec(
            (
                [finite32.clone(), finite32.clone(), finite32],
                any::<[f32; 2]>(),
            ),
            0..12,
        ),
    )
        .prop_flat_map(|(face, vertices)| {
            let n = vertices.len() as u32;
            let triangles = if n == 0 {
                Just(Vec::new()).boxed()
            } else {
                prop::collection::vec([0..n, 0..n, 0..n], 0..16).boxed()
            };
            (Just(face), Just(vertices), triangles)
        })
        .prop_map(|(face, vertices, triangles)| FaceMesh {
            face,
            positions: vertices.iter().map(|(p, _)| Vec3::from_array(*p)).collect(),
            uvs: vertices.iter().map(|(_, uv)| *uv).collect(),
            triangles,
        })
}

/// A mesh with its floats as bits (uvs may be NaN, and -0.0 must stay -0.0).
#[derive(Debug, PartialEq)]
struct MeshBits {
    face: Face,
    positions: Vec<[u32; 3]>,
    uvs: Vec<[u32; 2]>,
    triangles: Vec<[u32; 3]>,
}

fn mesh_bits(m: &FaceMesh) -> MeshBits {
    MeshBits {
        face: m.face,
        positions: m
            .positions
            .iter()
            .map(|p| p.to_array().map(f32::to_bits))
            .collect(),
        uvs: m.uvs.iter().map(|uv| uv.map(f32::to_bits)).collect(),
        triangles: m.triangles.clone(),
    }
}

proptest! {
    #![proptest_config(config())]

    #[test]
    fn face_meshes_read_back_bit_for_bit(
        at in any::<[f64; 3]>(),
        resolution in any::<u32>(),
        meshes in prop::collection::vec(face_mesh(), 0..7),
        cut in any::<prop::sample::Index>(),
    ) {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("facade.mesh");
        let bytes = write_binary(DVec3::from_array(at), resolution, &meshes);
        std::fs::write(&path, &bytes).unwrap();
        let (at2, res2, meshes2) = read_binary(&path).unwrap();
        prop_assert_eq!(at2.to_array().map(f64::to_bits), at.map(f64::to_bits));
        prop_assert_eq!(res2, resolution);
        prop_assert_eq!(
            meshes2.iter().map(mesh_bits).collect::<Vec<_>>(),
            meshes.iter().map(mesh_bits).collect::<Vec<_>>()
        );
        // A torn file (any proper prefix) or one with bytes after the meshes is refused.
        std::fs::write(&path, &bytes[..cut.index(bytes.len())]).unwrap();
        prop_assert!(read_binary(&path).is_err());
        let mut longer = bytes.clone();
        longer.push(0);
        std::fs::write(&path, &longer).unwrap();
        prop_assert!(read_binary(&path).is_err());
    }
}

// --- OpenEXR ---------------------------------------------------------------------------

const CHANNEL_NAMES: [&str; 8] = ["A", "B", "G", "R", "Z", "albedo.R", "normal.X", "zz"];

/// A small image: its window and up to four channels (name, half or float, samples).
fn exr_image() -> impl Strategy<Value = (Window, Vec<(String, bool, Vec<f32>)>)> {
    (1u32..7, 1u32..7, 0u32..4, 0u32..4, 0u32..3, 0u32..3).prop_flat_map(
        |(width, height, x, y, mx, my)| {
            let window = Window {
                x,
                y,
                width,
                height,
                full_width: x + width + mx,
                full_height: y + height + my,
            };
            let n = (width * height) as usize;
            let channels = prop::sample::subsequence(CHANNEL_NAMES.to_vec(), 1..5).prop_flat_map(
                move |names| {
                    names
                        .into_iter()
                        .map(|name| {
                            (
                                Just(name.to_string()),
                                any::<bool>(),
                                prop::collection::vec(any::<f32>(), n),
                            )
                        })
                        .collect::<Vec<_>>()
                },
            );
            (Just(window), channels)
        },
    )
}

proptest! {
    #![proptest_config(config())]

    /// Float channels keep every bit (NaN payloads and -0.0 included); half channels
    /// hold exactly the half nearest each value.
    #[test]
    fn exr_images_read_back_bit_for_bit((window, channels) in exr_image()) {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("image.exr");
        let out = channels
            .iter()
            .map(|(name, half, v)| OutChannel {
                name: name.clone(),
                samples: if *half {
                    ChannelSamples::F16(v.clone())
                } else {
                    ChannelSamples::F32(v.clone())
                },
            })
            .collect();
        exr_io::write(&path, window, out).unwrap();
        let image = exr_io::read(&path).unwrap();
        prop_assert_eq!((image.width, image.height), (window.width as usize, window.height as usize));
        prop_assert_eq!((image.x, image.y), (window.x as i32, window.y as i32));
        prop_assert_eq!(image.channels.len(), channels.len());
        for (name, half, v) in &channels {
            let read = image.channel(name).unwrap();
            let expected: Vec<u32> = v
                .iter()
                .map(|x| if *half { exr::prelude::f16::from_f32(*x).to_f32() } else { *x })
                .map(f32::to_bits)
                .collect();
            prop_assert_eq!(read.iter().map(|x| x.to_bits()).collect::<Vec<_>>(), expected, "{}", name);
        }
    }
}

// --- scene YAML and the stored scene ---------------------------------------------------

#[derive(Debug, Clone)]
struct GenMaterial {
    albedo: [f64; 3],
    two_sided: bool,
}

#[derive(Debug, Clone)]
enum GenTransform {
    None,
    Trs {
        scale: [f64; 3],
        rotations: Vec<([f64; 3], f64)>,
        translate: [f64; 3],
    },
    /// Three rows of an affine matrix.
    Matrix([[f64; 4]; 3]),
}

#[derive(Debug, Clone)]
struct GenObject {
    /// rectangle, cube, sphere.
    shape: usize,
    subdivisions: u32,
    material: Option<usize>,
    emission: Option<[f64; 3]>,
    flip_normals: bool,
    transform: GenTransform,
}

#[derive(Debug, Clone)]
struct GenScene {
    materials: Vec<GenMaterial>,
    objects: Vec<GenObject>,
    environment: Option<[f64; 3]>,
    sun: Option<([f64; 3], [f64; 3])>,
}

fn rgb(max: f64) -> impl Strategy<Value = [f64; 3]> {
    [0.0..=max, 0.0..=max, 0.0..=max]
}

/// A row of an affine matrix: linear part, then translation.
fn row() -> impl Strategy<Value = [f64; 4]> {
    [-5.0..5.0f64, -5.0..5.0f64, -5.0..5.0f64, -100.0..100.0f64]
}

fn transform() -> impl Strategy<Value = GenTransform> {
    let nonzero = prop_oneof![-10.0..-0.01f64, 0.01..10.0f64];
    let axis = [-1.0..1.0f64, -1.0..1.0f64, -1.0..1.0f64].prop_filter("a non-zero axis", |a| {
        a.iter().map(|c| c * c).sum::<f64>() > 1e-6
    });
    prop_oneof![
        Just(GenTransform::None),
        (
            [nonzero.clone(), nonzero.clone(), nonzero],
            prop::collection::vec((axis, -720.0..720.0f64), 0..3),
            [-1e3..1e3f64, -1e3..1e3f64, -1e3..1e3f64],
        )
            .prop_map(|(scale, rotations, translate)| GenTransform::Trs {
                scale,
                rotations,
                translate,
            }),
        [row(), row(), row()]
            .prop_filter("an invertible matrix", |m| {
                let d = m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1])
                    - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
                    + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0]);
                d.abs() > 1e-3
            })
            .prop_map(GenTransform::Matrix),
    ]
}

fn scene() -> impl Strategy<Value = GenScene> {
    prop::collection::vec((rgb(1.0), any::<bool>()), 1..4)
        .prop_flat_map(|materials| {
            let n = materials.len();
            let object = (
                0usize..3,
                0u32..3,
                proptest::option::weighted(0.8, 0..n),
                proptest::option::weighted(0.3, rgb(20.0)),
                any::<bool>(),
                transform(),
            )
                .prop_map(
                    |(shape, subdivisions, material, emission, flip_normals, transform)| {
                        GenObject {
                            shape,
                            subdivisions,
                            // Only emitters may go without a material.
                            emission: if material.is_none() {
                                Some(emission.unwrap_or([1.0, 2.0, 3.0]))
                            } else {
                                emission
                            },
                            material,
                            flip_normals,
                            transform,
                        }
                    },
                );
            (
                Just(materials),
                prop::collection::vec(object, 1..5),
                proptest::option::of(rgb(2.0)),
                proptest::option::of(([-1.0..1.0f64, 0.1..1.0f64, -1.0..1.0f64], rgb(100.0))),
            )
        })
        .prop_map(|(materials, objects, environment, sun)| GenScene {
            materials: materials
                .into_iter()
                .map(|(albedo, two_sided)| GenMaterial { albedo, two_sided })
                .collect(),
            objects,
            environment,
            sun,
        })
}

const SHAPES: [&str; 3] = ["rectangle", "cube", "sphere"];

/// How a number is written: shortest round-trip decimal, or scientific.
fn num(v: f64, scientific: bool) -> String {
    if scientific {
        format!("{v:e}")
    } else {
        format!("{v:?}")
    }
}

fn list(v: &[f64], sci: bool) -> String {
    let items: Vec<String> = v.iter().map(|x| num(*x, sci)).collect();
    format!("[{}]", items.join(", "))
}

/// The scene as one-line flow mappings, keys in one order.
fn flow_yaml(s: &GenScene) -> String {
    let mut y = String::from("materials:\n");
    for (i, m) in s.materials.iter().enumerate() {
        let _ = writeln!(
            y,
            "  m{i}: {{ diffuse: {}, two_sided: {} }}",
            list(&m.albedo, false),
            m.two_sided
        );
    }
    y.push_str("objects:\n");
    for (i, o) in s.objects.iter().enumerate() {
        let mut fields = vec![
            format!("name: object{i}"),
            format!("shape: {}", SHAPES[o.shape]),
        ];
        if o.shape == 2 {
            fields.push(format!("subdivisions: {}", o.subdivisions));
        }
        if let Some(m) = o.material {
            fields.push(format!("material: m{m}"));
        }
        if let Some(e) = o.emission {
            fields.push(format!("emission: {}", list(&e, false)));
        }
        fields.push(format!("flip_normals: {}", o.flip_normals));
        match &o.transform {
            GenTransform::None => {}
            GenTransform::Trs {
                scale,
                rotations,
                translate,
            } => {
                let rot: Vec<String> = rotations
                    .iter()
                    .map(|(a, d)| {
                        format!(
                            "{{ axis: {}, degrees: {} }}",
                            list(a, false),
                            num(*d, false)
                        )
                    })
                    .collect();
                fields.push(format!(
                    "transform: {{ scale: {}, rotate: [{}], translate: {} }}",
                    list(scale, false),
                    rot.join(", "),
                    list(translate, false)
                ));
            }
            GenTransform::Matrix(rows) => {
                let rows: Vec<String> = rows.iter().map(|r| list(r, false)).collect();
                fields.push(format!("transform: {{ matrix: [{}] }}", rows.join(", ")));
            }
        }
        let _ = writeln!(y, "  - {{ {} }}", fields.join(", "));
    }
    if let Some(c) = s.environment {
        let _ = writeln!(y, "environment: {{ constant: {} }}", list(&c, false));
    }
    if let Some((d, r)) = s.sun {
        let _ = writeln!(
            y,
            "sun: {{ direction: {}, radiance: {} }}",
            list(&d, false),
            list(&r, false)
        );
    }
    y
}

/// The same scene written otherwise: block style, keys in another order, comments,
/// other names (material names renamed throughout), scientific numbers, a camera, and
/// defaults spelled out or left out.
fn block_yaml(s: &GenScene) -> String {
    let mut y = String::from("# the same scene, written otherwise\n");
    if let Some((d, r)) = s.sun {
        let _ = writeln!(
            y,
            "sun:\n  radiance: {}\n  direction: {}",
            list(&r, true),
            list(&d, true)
        );
    }
    y.push_str("cameras:\n  extra:\n    position: [0, 0, 5]\n    look_at: [0, 0, 0]\n    fov: 45\n    resolution: [8, 8]\n");
    y.push_str("objects:\n");
    for (i, o) in s.objects.iter().enumerate() {
        let _ = writeln!(y, "  # object {i}");
        let _ = writeln!(y, "  - flip_normals: {}", o.flip_normals);
        match &o.transform {
            GenTransform::None if i % 2 == 0 => y.push_str("    transform: {}\n"),
            GenTransform::None => {}
            GenTransform::Trs {
                scale,
                rotations,
                translate,
            } => {
                let _ = writeln!(
                    y,
                    "    transform:\n      translate: {}",
                    list(translate, true)
                );
                if rotations.len() == 1 {
                    let (a, d) = &rotations[0];
                    let _ = writeln!(
                        y,
                        "      rotate: {{ degrees: {}, axis: {} }}",
                        num(*d, true),
                        list(a, true)
                    );
                } else if !rotations.is_empty() {
                    y.push_str("      rotate:\n");
                    for (a, d) in rotations {
                        let _ = writeln!(
                            y,
                            "        - axis: {}\n          degrees: {}",
                            list(a, true),
                            num(*d, true)
                        );
                    }
                }
                if scale[0] == scale[1] && scale[1] == scale[2] {
                    let _ = writeln!(y, "      scale: {}", num(scale[0], true));
                } else {
                    let _ = writeln!(y, "      scale: {}", list(scale, true));
                }
            }
            GenTransform::Matrix(rows) => {
                y.push_str("    transform:\n      matrix:\n");
                for r in rows {
                    let _ = writeln!(y, "        - {}", list(r, true));
                }
                y.push_str("        - [0, 0, 0, 1]\n");
            }
        }
        if let Some(e) = o.emission {
            let _ = writeln!(y, "    emission: {}", list(&e, true));
        }
        if let Some(m) = o.material {
            let _ = writeln!(y, "    material: \"paint {m}\"");
        }
        if o.shape == 2 && o.subdivisions != 4 {
            let _ = writeln!(y, "    subdivisions: {}", o.subdivisions);
        }
        let _ = writeln!(
            y,
            "    shape: {}\n    name: thing-{}",
            SHAPES[o.shape],
            100 - i
        );
    }
    if let Some(c) = s.environment {
        let _ = writeln!(y, "environment:\n  constant: {}", list(&c, true));
    }
    y.push_str("materials:\n");
    for (i, m) in s.materials.iter().enumerate() {
        let _ = writeln!(
            y,
            "  \"paint {i}\":\n    diffuse: {}",
            list(&m.albedo, true)
        );
        if m.two_sided {
            y.push_str("    two_sided: true\n");
        }
    }
    y
}

/// A sphere left at the default subdivision level in the flow form.
fn with_default_subdivisions(mut s: GenScene) -> GenScene {
    for o in &mut s.objects {
        if o.shape == 2 && o.subdivisions == 0 {
            o.subdivisions = 4;
        }
    }
    s
}

proptest! {
    #![proptest_config(config())]

    #[test]
    fn a_scene_written_two_ways_has_one_content_hash(s in scene().prop_map(with_default_subdivisions)) {
        let dir = tempfile::tempdir().unwrap();
        let load = |text: &str| {
            facade::scene::load_str(text, &dir.path().join("scene.yaml"))
                .unwrap_or_else(|e| panic!("{e}\n{text}"))
        };
        let (flow, block) = (flow_yaml(&s), block_yaml(&s));
        let a = load(&flow);
        let b = load(&block);
        let hash = facade::fuzzing::scene_content_hash;
        prop_assert_eq!(hash(&a), hash(&b), "\n{}\n{}", flow, block);
        prop_assert_eq!(a.triangle_count(), b.triangle_count());

        // Content does change it: one albedo channel moved.
        let mut other = s.clone();
        let c = &mut other.materials[0].albedo[0];
        *c = if *c < 0.5 { *c + 0.25 } else { *c - 0.25 };
        prop_assert_ne!(hash(&load(&flow_yaml(&other))), hash(&a));

        // The stored scene (what a farm node renders) is the loaded one.
        let stored = facade::fuzzing::store_and_read_scene(&a).unwrap();
        prop_assert_eq!(hash(&stored), hash(&a));
        prop_assert_eq!(&stored.materials, &a.materials);
        prop_assert_eq!(stored.meshes.len(), a.meshes.len());
        for (m, n) in stored.meshes.iter().zip(&a.meshes) {
            prop_assert_eq!(&m.triangles, &n.triangles);
            prop_assert_eq!(
                m.positions.iter().map(|p| p.to_array().map(f64::to_bits)).collect::<Vec<_>>(),
                n.positions.iter().map(|p| p.to_array().map(f64::to_bits)).collect::<Vec<_>>()
            );
            prop_assert_eq!((m.material, m.emission, &m.name), (n.material, n.emission, &n.name));
        }
    }
}
