//! mesh_face: one face's mesh, from all six assembled faces (the default sky distance
//! comes from the farthest depth of the whole capture). Writes `mesh.bin` (the binary
//! mesh format of `asset`) and `mesh.json` (its statistics and depth error).

use super::{MeshSummary, Outcome, Result, TaskInput, six_faces, write_file, write_json};
use crate::asset;
use crate::facade::bake::{depth_range, sky_distance};
use crate::facade::mesh;
use glam::DVec3;

pub(super) fn run(t: &TaskInput) -> Result<Outcome> {
    let p = t.params.mesh()?;
    let first = t.upstream[0].params.face()?;
    let faces = six_faces(t, first.resolution)?;
    let sky = sky_distance(p.mesh.sky_distance, depth_range(&faces));
    let c = &faces[p.face.index()];
    let (m, stats) = mesh::mesh_face(c, &p.mesh, sky)?;
    let error = mesh::depth_error(&m, c, sky);
    // The binary format's header holds a capture point; a face's mesh is relative to it
    // and the asset task writes the real one, so the origin stands in here.
    write_file(
        &t.out.join("mesh.bin"),
        &asset::write_binary(DVec3::ZERO, first.resolution, std::slice::from_ref(&m)),
    )?;
    write_json(
        &t.out.join("mesh.json"),
        &MeshSummary {
            sky_distance: sky,
            face: mesh::face_summary(&m, stats, error),
        },
    )?;
    Ok(Outcome {
        log: format!(
            "face {}: {} triangles, max depth error {:.3e}",
            p.face,
            m.triangles.len(),
            error.max_relative
        ),
        ..Default::default()
    })
}
