//! The asset's text forms, for other tools: `facade.usda` (USD ASCII) and `facade.obj`.

use super::{FaceMesh, face_image_name};
use glam::{DVec3, Vec3};
use std::fmt::Write as _;

fn usd_float(v: f32) -> String {
    // Shortest round-trip form; USD reads it back exactly.
    format!("{v:?}")
}

/// USD ASCII: the six meshes under one Xform at the capture point, each bound to its own
/// emissive UsdPreviewSurface textured by its face image.
pub(crate) fn usda(at: DVec3, meshes: &[FaceMesh]) -> String {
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
pub(crate) fn obj(at: DVec3, meshes: &[FaceMesh]) -> String {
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
