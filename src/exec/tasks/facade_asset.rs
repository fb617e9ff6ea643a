//! facade_asset: the Facade asset directory (faces, meshes, USD, OBJ, manifest) from the
//! six assembled faces and six meshes upstream. The manifest is built by the same
//! `asset::Manifest::new` as `facade bake`'s, from the settings the tiles ran with.

use super::{MeshSummary, Outcome, Result, TaskError, TaskInput, read_json, six_faces};
use crate::asset::{self, AssetContent, FaceMesh, Manifest};
use crate::facade::bake::depth_range;
use crate::plan::TaskKind;

pub(super) fn run(t: &TaskInput) -> Result<Outcome> {
    let p = t.params.asset()?;
    let faces = six_faces(t, p.settings.capture.resolution)?;
    let mut meshes: Vec<(FaceMesh, MeshSummary)> = Vec::new();
    for u in t.upstream.iter().filter(|u| u.kind == TaskKind::MeshFace) {
        let bin = t.cache.output(&u.manifest.key, "mesh.bin");
        let (_, _, mut m) = asset::read_binary(&bin)?;
        let s: MeshSummary = read_json(&t.cache.output(&u.manifest.key, "mesh.json"))?;
        let fm = m.pop().ok_or_else(|| TaskError::UpstreamOutput {
            path: bin.clone(),
            what: "holds no face mesh".into(),
        })?;
        meshes.push((fm, s));
    }
    meshes.sort_by_key(|(m, _)| m.face);
    if meshes.len() != 6 {
        return Err(TaskError::Plan(format!(
            "expected the 6 face meshes upstream, found {}",
            meshes.len()
        )));
    }
    // Every face was meshed with the same sky distance (it comes from all six faces).
    let sky = meshes[0].1.sky_distance;
    let build_cpu: f64 = t.transitive.iter().map(|m| m.cpu_seconds).sum();
    let rays: u64 = t.transitive.iter().map(|m| m.rays).sum();
    let summaries = meshes.iter().map(|(_, s)| s.face.clone()).collect();
    let manifest = Manifest::new(&p.settings, sky, depth_range(&faces), summaries, rays);
    let ms: Vec<FaceMesh> = meshes.into_iter().map(|(m, _)| m).collect();
    let written = asset::write_asset(
        &t.out.join("asset"),
        AssetContent {
            captures: &faces,
            meshes: &ms,
            manifest,
        },
    )?;
    Ok(Outcome {
        log: format!(
            "{} triangles, build {:.2} CPU s over {} tasks",
            written.triangles,
            build_cpu,
            t.transitive.len()
        ),
        ..Default::default()
    })
}
