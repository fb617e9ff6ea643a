//! Writes a facade scene as a Mitsuba 3 scene: its resolved triangles (every object,
//! after transforms and primitives) as one binary PLY per mesh, and an XML file that
//! names them, so Mitsuba renders the same geometry, materials, lights and camera.
//!
//!     cargo run --release --example export_mitsuba -- (SCENE.yaml | street) OUT_DIR [--spp N]
//!
//! `street` is the demo set with shot sh010's camera at 320x180 (see `bench_render`).
//! Materials become Lambertian `diffuse` (in `twosided` where two-sided; Mitsuba's
//! one-sided diffuse is black from behind, as ours); a mesh without material reflects
//! nothing (reflectance 0); emission becomes an `area` emitter; a constant environment a
//! `constant` emitter, a map an `envmap` (its file and rotation). Faces use geometric
//! normals (`face_normals`), as facade shades. A sun has no Mitsuba equivalent here: it is
//! refused. Integrator `path`, unbounded depth, box filter, as `tests/tools/bench_mitsuba.py`
//! expects.

use facade::scene::{self, Environment};
use std::fmt::Write as _;
use std::io::Write as _;
use std::path::Path;

#[path = "shared/street.rs"]
mod street;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let (Some(what), Some(out)) = (args.get(1), args.get(2)) else {
        eprintln!("usage: export_mitsuba (SCENE.yaml | street) OUT_DIR [--spp N]");
        std::process::exit(2);
    };
    let spp: u32 = args
        .iter()
        .skip_while(|a| *a != "--spp")
        .nth(1)
        .map_or(16, |v| v.parse().expect("--spp N"));
    let scene = if what == "street" {
        scene::load_str(&street::street_yaml(320, 180), Path::new("street.yaml"))
    } else {
        scene::load_file(Path::new(what))
    }
    .unwrap_or_else(|e| panic!("{what}: {e}"));
    assert!(scene.sun.is_none(), "a sun can't be exported");
    let out = Path::new(out);
    std::fs::create_dir_all(out).unwrap();
    let v3 = |v: [f64; 3]| format!("{}, {}, {}", v[0], v[1], v[2]);

    let mut x = String::from("<scene version=\"3.0.0\">\n");
    x += "  <integrator type=\"path\"><integer name=\"max_depth\" value=\"-1\"/></integrator>\n";
    let cam = &scene.cameras[0];
    let (l, u, f, p) = (cam.left, cam.up, cam.forward, cam.position);
    // The axis type isn't public; its variants are Mitsuba's names capitalised.
    let fov_axis = format!("{:?}", cam.fov_axis).to_lowercase();
    let _ = writeln!(
        x,
        "  <sensor type=\"perspective\">\n    <float name=\"fov\" value=\"{}\"/><string name=\"fov_axis\" value=\"{fov_axis}\"/>\n    <float name=\"near_clip\" value=\"{}\"/><float name=\"far_clip\" value=\"{}\"/>\n    <transform name=\"to_world\"><matrix value=\"{} {} {} {} {} {} {} {} {} {} {} {} 0 0 0 1\"/></transform>\n    <sampler type=\"independent\"><integer name=\"sample_count\" value=\"{spp}\"/></sampler>\n    <film type=\"hdrfilm\"><integer name=\"width\" value=\"{}\"/><integer name=\"height\" value=\"{}\"/><rfilter type=\"box\"/></film>\n  </sensor>",
        cam.fov_degrees,
        cam.near,
        cam.far,
        l.x,
        u.x,
        f.x,
        p.x,
        l.y,
        u.y,
        f.y,
        p.y,
        l.z,
        u.z,
        f.z,
        p.z,
        cam.width,
        cam.height
    );
    for (i, m) in scene.materials.iter().enumerate() {
        let a = m.albedo.as_dvec3().to_array();
        let bsdf = format!(
            "<bsdf type=\"diffuse\"><rgb name=\"reflectance\" value=\"{}\"/></bsdf>",
            v3(a)
        );
        let _ = if m.two_sided {
            writeln!(x, "  <bsdf type=\"twosided\" id=\"m{i}\">{bsdf}</bsdf>")
        } else {
            writeln!(
                x,
                "  {}",
                bsdf.replacen("<bsdf", &format!("<bsdf id=\"m{i}\""), 1)
            )
        };
    }
    x += "  <bsdf type=\"diffuse\" id=\"black\"><rgb name=\"reflectance\" value=\"0, 0, 0\"/></bsdf>\n";
    let mut triangles = 0;
    for (i, mesh) in scene.meshes.iter().enumerate() {
        let name = format!("mesh{i:05}.ply");
        write_ply(&out.join(&name), mesh);
        triangles += mesh.triangles.len();
        let bsdf = mesh
            .material
            .map_or("black".to_string(), |m| format!("m{m}"));
        let _ = write!(
            x,
            "  <shape type=\"ply\"><string name=\"filename\" value=\"{name}\"/><boolean name=\"face_normals\" value=\"true\"/><ref id=\"{bsdf}\"/>"
        );
        if let Some(e) = mesh.emission {
            let _ = write!(
                x,
                "<emitter type=\"area\"><rgb name=\"radiance\" value=\"{}\"/></emitter>",
                v3(e.as_dvec3().to_array())
            );
        }
        x += "</shape>\n";
    }
    match &scene.environment {
        None => {}
        Some(Environment::Constant(c)) => {
            let _ = writeln!(
                x,
                "  <emitter type=\"constant\"><rgb name=\"radiance\" value=\"{}\"/></emitter>",
                v3(c.as_dvec3().to_array())
            );
        }
        Some(Environment::Map(m)) => {
            let r = m.to_world;
            let _ = writeln!(
                x,
                "  <emitter type=\"envmap\"><string name=\"filename\" value=\"{}\"/><transform name=\"to_world\"><matrix value=\"{} {} {} 0 {} {} {} 0 {} {} {} 0 0 0 0 1\"/></transform></emitter>",
                m.path.display(),
                r.x_axis.x,
                r.y_axis.x,
                r.z_axis.x,
                r.x_axis.y,
                r.y_axis.y,
                r.z_axis.y,
                r.x_axis.z,
                r.y_axis.z,
                r.z_axis.z
            );
        }
    }
    x += "</scene>\n";
    std::fs::write(out.join("scene.xml"), x).unwrap();
    println!(
        "wrote {} ({} meshes, {triangles} triangles)",
        out.join("scene.xml").display(),
        scene.meshes.len()
    );
}

/// Binary little-endian PLY: float x y z per vertex (world units), uchar-int lists of faces.
fn write_ply(path: &Path, mesh: &scene::Mesh) {
    let mut b = Vec::new();
    let _ = write!(
        b,
        "ply\nformat binary_little_endian 1.0\nelement vertex {}\nproperty float x\nproperty float y\nproperty float z\nelement face {}\nproperty list uchar int vertex_indices\nend_header\n",
        mesh.positions.len(),
        mesh.triangles.len()
    );
    for p in &mesh.positions {
        for c in p.as_vec3().to_array() {
            b.extend_from_slice(&c.to_le_bytes());
        }
    }
    for t in &mesh.triangles {
        b.push(3);
        for i in t {
            b.extend_from_slice(&i.to_le_bytes());
        }
    }
    std::fs::File::create(path).unwrap().write_all(&b).unwrap();
}
