//! Wavefront OBJ geometry: positions, faces, and the vertex normals and texture
//! coordinates shading uses (.mtl files are not: materials come from the scene file).

use super::primitives::TriMesh;
use glam::{DVec3, Vec2};
use std::path::Path;

/// Why an OBJ could not be used. `line` is 1-based where known.
#[derive(Debug)]
pub(crate) struct ObjError {
    pub line: Option<u64>,
    pub message: String,
}

/// An OBJ's triangles with, per vertex, what the file gave of normals and texture
/// coordinates (each either for every vertex or empty).
#[derive(Debug)]
pub(crate) struct ObjMesh {
    pub shape: TriMesh,
    /// Unit normals, in the file's (object) space.
    pub normals: Vec<DVec3>,
    pub uvs: Vec<Vec2>,
    /// What was given for some corners only, and so not kept (for a warning).
    pub partial: Vec<&'static str>,
}

pub(crate) fn load(path: &Path) -> Result<ObjMesh, ObjError> {
    let text = crate::fsread::read_to_string(path).map_err(|e| ObjError {
        line: None,
        message: format!("cannot read OBJ file {}: {e}", path.display()),
    })?;
    // One index per vertex: a corner's position, texture coordinate and normal become one
    // vertex (as Mitsuba's OBJ loader does), so attributes are indexed like positions.
    let options = tobj::LoadOptions {
        triangulate: true,
        single_index: true,
        ..Default::default()
    };
    let used = used_statements(&text).map_err(|(line, problem)| ObjError {
        line: Some(line),
        message: format!("malformed OBJ file {}: {problem}", path.display()),
    })?;
    let (models, _materials) = tobj::load_obj_buf(&mut used.as_bytes(), &options, |_| {
        // Materials come from the scene file: an OBJ's mtllib is ignored, not an error.
        Ok((Vec::new(), Default::default()))
    })
    .map_err(|e| ObjError {
        line: None,
        message: format!("malformed OBJ file {}: {e}", path.display()),
    })?;

    let mut out = ObjMesh {
        shape: TriMesh {
            positions: Vec::new(),
            triangles: Vec::new(),
        },
        normals: Vec::new(),
        uvs: Vec::new(),
        partial: Vec::new(),
    };
    let mesh = &mut out.shape;
    let (mut with_normals, mut with_uvs) = (0usize, 0usize);
    let (mut partial_normals, mut partial_uvs) = (false, false);
    for model in &models {
        let m = &model.mesh;
        let base = mesh.positions.len() as u32;
        let vertices = m.positions.len() / 3;
        for p in m.positions.chunks_exact(3) {
            // Finite: checked line by line in `used_statements`.
            mesh.positions
                .push(DVec3::new(p[0] as f64, p[1] as f64, p[2] as f64));
        }
        // Kept where every vertex has one: given for some corners only, tobj's arrays are
        // out of step with the positions (and there is nothing to interpolate).
        if m.normals.len() == vertices * 3 && vertices > 0 {
            with_normals += vertices;
            out.normals.extend(
                m.normals
                    .chunks_exact(3)
                    .map(|n| DVec3::new(n[0] as f64, n[1] as f64, n[2] as f64).normalize()),
            );
        } else {
            partial_normals |= !m.normals.is_empty();
        }
        if m.texcoords.len() == vertices * 2 && vertices > 0 {
            with_uvs += vertices;
            out.uvs
                .extend(m.texcoords.chunks_exact(2).map(|t| Vec2::new(t[0], t[1])));
        } else {
            partial_uvs |= !m.texcoords.is_empty();
        }
        for t in m.indices.chunks_exact(3) {
            mesh.triangles.push([base + t[0], base + t[1], base + t[2]]);
        }
    }
    let vertices = mesh.positions.len();
    // One model with and another without: partial too.
    if partial_normals || (with_normals != 0 && with_normals != vertices) {
        out.partial.push("normals");
        out.normals.clear();
    }
    if partial_uvs || (with_uvs != 0 && with_uvs != vertices) {
        out.partial.push("texture coordinates");
        out.uvs.clear();
    }
    if mesh.triangles.is_empty() {
        return Err(ObjError {
            line: None,
            message: format!("OBJ file {} has no faces", path.display()),
        });
    }
    Ok(out)
}

/// The statements of an OBJ this loader uses, line for line (so that line numbers stay):
/// `v` with its three coordinates, `vt` with two, `vn` with three, `f` and `l`, `o` and
/// `g`; vertex colours and everything else are dropped. Numbers are checked to be
/// finite (and normals non-zero) here, where the line is known. tobj indexes texture
/// coordinates and normals with unchecked arithmetic (a normal index near 2^64 / 3 made
/// it index out of bounds: tests/data/fuzz/obj/), so every corner's indices are checked
/// here first. Errors: the 1-based line and what is wrong.
fn used_statements(text: &str) -> Result<String, (u64, String)> {
    let (mut positions, mut texcoords, mut normals) = (0usize, 0usize, 0usize);
    let mut out = String::with_capacity(text.len());
    for (i, line) in text.lines().enumerate() {
        let at = i as u64 + 1;
        let mut words = line.split_whitespace();
        let numbers = |keyword: &str, words: std::str::SplitWhitespace, n: usize| {
            let values: Vec<&str> = words.take(n).collect();
            let parsed: Vec<f32> = values.iter().filter_map(|w| w.parse().ok()).collect();
            if parsed.len() != n {
                return Err((at, format!("`{keyword}` needs {n} numbers, found `{line}`")));
            }
            if let Some(bad) = parsed.iter().find(|x| !x.is_finite()) {
                return Err((
                    at,
                    format!("`{keyword}` has a value that is not finite: {bad}"),
                ));
            }
            Ok((values.join(" "), parsed))
        };
        match words.next() {
            Some("v") => {
                // Finite as tobj reads it (f32: 1e39 would become infinite); a word that
                // is no number is tobj's parse error.
                let values: Vec<&str> = words.take(3).collect();
                if let Some(bad) = values
                    .iter()
                    .find(|w| w.parse::<f32>().is_ok_and(|x| !x.is_finite()))
                {
                    return Err((at, format!("vertex {} is not finite: {bad}", positions + 1)));
                }
                positions += 1;
                out.push('v');
                for w in values {
                    out.push(' ');
                    out.push_str(w);
                }
            }
            Some("vt") => {
                let (kept, _) = numbers("vt", words, 2)?;
                texcoords += 1;
                out.push_str("vt ");
                out.push_str(&kept);
            }
            Some("vn") => {
                let (kept, n) = numbers("vn", words, 3)?;
                if n.iter().all(|x| *x == 0.0) {
                    return Err((
                        at,
                        "`vn` is the zero vector: a normal needs a direction".into(),
                    ));
                }
                normals += 1;
                out.push_str("vn ");
                out.push_str(&kept);
            }
            Some(k @ ("f" | "l")) => {
                out.push_str(k);
                for corner in words {
                    let parts: Vec<&str> = corner.split('/').collect();
                    let bad = |what: &str| Err((at, format!("face corner `{corner}`: {what}")));
                    if parts.len() > 3 {
                        return bad("expected P, P/T, P//N or P/T/N");
                    }
                    for (part, count, what) in
                        [(1, texcoords, "texture coordinate"), (2, normals, "normal")]
                    {
                        let Some(p) = parts.get(part).filter(|p| !p.is_empty()) else {
                            continue;
                        };
                        // 1-based, or negative: counted back from the last one so far.
                        let ok = match p.parse::<i64>() {
                            Ok(x) if x > 0 => (x as u64) <= count as u64,
                            Ok(x) if x < 0 => x.unsigned_abs() <= count as u64,
                            _ => false,
                        };
                        if !ok {
                            return bad(&format!(
                                "no {what} {p} (the file has {count} before this line)"
                            ));
                        }
                    }
                    out.push(' ');
                    // No position: index 0, which tobj refuses as out of range.
                    out.push_str(if parts[0].is_empty() { "0" } else { parts[0] });
                    for p in &parts[1..] {
                        out.push('/');
                        out.push_str(p);
                    }
                }
            }
            Some("o" | "g") => out.push_str(line),
            _ => {}
        }
        out.push('\n');
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn used_statements_reach_tobj_line_for_line() {
        let text = "# c\nv 1 2 3 0.5 0.5 0.5\nvn 0 0 1\nvt 0 1 0\ng a b\nf 1/1/1 2//1 3/-1\nf 1 /1 3\nl -1/1 4\r\nusemtl m\n";
        assert_eq!(
            used_statements(text).unwrap(),
            "\nv 1 2 3\nvn 0 0 1\nvt 0 1\ng a b\nf 1/1/1 2//1 3/-1\nf 1 0/1 3\nl -1/1 4\n\n"
        );
        // Indices are checked before tobj sees them: it is not trusted with them.
        for (face, why) in [
            (
                "f 1//6148914691236517206 1 1",
                "no normal 6148914691236517206",
            ),
            ("f 1//-2 1 1", "no normal -2"),
            ("f 1/2 1 1", "no texture coordinate 2"),
            ("f 1/0 1 1", "no texture coordinate 0"),
            ("f 1/x 1 1", "no texture coordinate x"),
            ("f 1/1/1/1 1 1", "expected P, P/T, P//N or P/T/N"),
        ] {
            let text = format!("v 0 0 0\nvt 0 0\nvn 0 0 1\n{face}\n");
            let (line, message) = used_statements(&text).unwrap_err();
            assert_eq!(line, 4, "{face}");
            assert!(message.contains(why), "{face}: {message}");
        }
        // So are the numbers, at their line.
        for (bad, why) in [
            ("v 0 nan 0", "not finite"),
            ("v 0 1e39 0", "not finite"),
            ("vt 0", "needs 2 numbers"),
            ("vt 0 inf", "not finite"),
            ("vn 0 0", "needs 3 numbers"),
            ("vn 0 0 0", "zero vector"),
        ] {
            let (line, message) = used_statements(&format!("v 0 0 0\n{bad}\n")).unwrap_err();
            assert_eq!(line, 2, "{bad}");
            assert!(message.contains(why), "{bad}: {message}");
        }
    }

    #[test]
    fn normals_and_texture_coordinates_follow_their_vertices() {
        let dir = std::env::temp_dir().join(format!("facade-obj-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("quad.obj");
        // One position used with two normals: two vertices.
        std::fs::write(
            &path,
            "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nvt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\nvn 0 0 2\nvn 0 1 1\n\
             f 1/1/1 2/2/1 3/3/2\nf 1/1/2 3/3/2 4/4/2\n",
        )
        .unwrap();
        let m = load(&path).unwrap();
        assert_eq!(m.shape.triangles.len(), 2);
        assert_eq!(m.shape.positions.len(), m.normals.len());
        assert_eq!(m.shape.positions.len(), m.uvs.len());
        for (t, want_normal) in m.shape.triangles.iter().zip([[0, 0, 2], [0, 1, 1]]) {
            let _ = want_normal;
            for &i in t {
                let (p, uv) = (m.shape.positions[i as usize], m.uvs[i as usize]);
                // vt k belongs to v k here: (u, v) = (x, y).
                assert_eq!((uv.x as f64, uv.y as f64), (p.x, p.y));
                assert!((m.normals[i as usize].length() - 1.0).abs() < 1e-12);
            }
        }
        assert_eq!(m.normals[m.shape.triangles[0][0] as usize], DVec3::Z);
        // Texture coordinates for some corners only: not kept, and said so.
        std::fs::write(
            &path,
            "v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nvn 0 0 1\nf 1/1/1 2//1 3//1\n",
        )
        .unwrap();
        let m = load(&path).unwrap();
        assert!(m.uvs.is_empty() && m.normals.len() == 3);
        assert_eq!(m.partial, ["texture coordinates"]);
        let _ = std::fs::remove_dir_all(&dir);
    }
}
