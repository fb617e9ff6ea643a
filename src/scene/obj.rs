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
    let (models, _materials) = tobj::load_obj_buf(&mut text.as_bytes(), &options, |_| {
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
    fn finds_the_line_of_a_vertex() {
        let text = "# c\nv 0 0 0\nvn 0 0 1\nv 1 0 0\nv nan 0 0\nf 1 2 3\n";
        assert_eq!(nth_vertex_line(text, 2), Some(5));
    }
}
