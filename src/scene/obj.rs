//! Wavefront OBJ geometry (positions and faces; normals, UVs and .mtl files are not used:
//! shading uses the geometric normal and the material comes from the scene file).

use super::primitives::TriMesh;
use glam::DVec3;
use std::path::Path;

/// Why an OBJ could not be used. `line` is 1-based where known.
#[derive(Debug)]
pub(crate) struct ObjError {
    pub line: Option<u64>,
    pub message: String,
}

pub(crate) fn load(path: &Path) -> Result<TriMesh, ObjError> {
    let text = crate::fsread::read_to_string(path).map_err(|e| ObjError {
        line: None,
        message: format!("cannot read OBJ file {}: {e}", path.display()),
    })?;
    let options = tobj::LoadOptions {
        triangulate: true,
        single_index: false,
        ..Default::default()
    };
    let used = positions_and_faces(&text).map_err(|(line, problem)| ObjError {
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

    let mut mesh = TriMesh {
        positions: Vec::new(),
        triangles: Vec::new(),
    };
    for model in &models {
        let m = &model.mesh;
        let base = mesh.positions.len() as u32;
        let first_vertex = mesh.positions.len();
        for (k, p) in m.positions.chunks_exact(3).enumerate() {
            let v = DVec3::new(p[0] as f64, p[1] as f64, p[2] as f64);
            if !v.is_finite() {
                return Err(ObjError {
                    line: nth_vertex_line(&text, first_vertex + k),
                    message: format!(
                        "vertex {} of {} is not finite: {v}",
                        first_vertex + k + 1,
                        path.display()
                    ),
                });
            }
            mesh.positions.push(v);
        }
        for t in m.indices.chunks_exact(3) {
            mesh.triangles.push([base + t[0], base + t[1], base + t[2]]);
        }
    }
    if mesh.triangles.is_empty() {
        return Err(ObjError {
            line: None,
            message: format!("OBJ file {} has no faces", path.display()),
        });
    }
    Ok(mesh)
}

/// The statements of an OBJ this loader uses, line for line (so that line numbers stay):
/// `v` with its three coordinates, `f` and `l` with each corner's position index, `o`
/// and `g`. Normals, texture coordinates and vertex colours are not used, and tobj
/// indexes them with unchecked arithmetic (a normal index near 2^64 / 3 made it index
/// out of bounds: tests/data/fuzz/obj/), so it is not handed them; their indices are
/// checked here instead. Errors: the 1-based line and what is wrong.
fn positions_and_faces(text: &str) -> Result<String, (u64, String)> {
    let (mut texcoords, mut normals) = (0usize, 0usize);
    let mut out = String::with_capacity(text.len());
    for (i, line) in text.lines().enumerate() {
        let mut words = line.split_whitespace();
        match words.next() {
            Some("v") => {
                out.push('v');
                for w in words.take(3) {
                    out.push(' ');
                    out.push_str(w);
                }
            }
            Some("vt") => texcoords += 1,
            Some("vn") => normals += 1,
            Some(k @ ("f" | "l")) => {
                out.push_str(k);
                for corner in words {
                    let parts: Vec<&str> = corner.split('/').collect();
                    let bad =
                        |what: &str| Err((i as u64 + 1, format!("face corner `{corner}`: {what}")));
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
                }
            }
            Some("o" | "g") => out.push_str(line),
            _ => {}
        }
        out.push('\n');
    }
    Ok(out)
}

/// The 1-based line of the `index`-th (0-based) `v` statement, to point at a bad vertex.
fn nth_vertex_line(text: &str, index: usize) -> Option<u64> {
    text.lines()
        .enumerate()
        .filter(|(_, l)| l.trim_start().starts_with("v ") || l.trim_start().starts_with("v\t"))
        .nth(index)
        .map(|(i, _)| i as u64 + 1)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_positions_and_faces_reach_tobj_line_for_line() {
        let text = "# c\nv 1 2 3 0.5 0.5 0.5\nvn 0 0 1\nvt 0 1\ng a b\nf 1/1/1 2//1 3/-1\nf 1 /1 3\nl -1/1 4\r\nusemtl m\n";
        assert_eq!(
            positions_and_faces(text).unwrap(),
            "\nv 1 2 3\n\n\ng a b\nf 1 2 3\nf 1 0 3\nl -1 4\n\n"
        );
        // Indices of what is not used are still checked: tobj is not trusted with them.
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
            let (line, message) = positions_and_faces(&text).unwrap_err();
            assert_eq!(line, 4, "{face}");
            assert!(message.contains(why), "{face}: {message}");
        }
    }

    #[test]
    fn finds_the_line_of_a_vertex() {
        let text = "# c\nv 0 0 0\nvn 0 0 1\nv 1 0 0\nv nan 0 0\nf 1 2 3\n";
        assert_eq!(nth_vertex_line(text, 2), Some(5));
    }
}
