//! validation_render: one validated frame of a shot, with the full set or with its
//! Facade, as two independent half-sample renders (their mean is the image, their
//! difference estimates its noise). Writes `image.exr`, `half_a.exr`, `half_b.exr`,
//! `stats.json`.

use super::{Outcome, Result, TaskError, TaskInput, params, write_json, write_rgbaz};
use crate::asset;
use crate::plan::{InputRole, RenderParams, TaskKind, Variant};
use crate::render::{self, Prepared, RenderSettings};
use crate::scene::{Camera, FacadeInstance, FovAxis, Scene};
use crate::settings::Spp;
use glam::DVec3;
use std::sync::Arc;

/// The camera of a validation render.
pub(crate) fn camera_of(p: &RenderParams) -> Camera {
    let c = &p.camera;
    let (pos, look, up) = (
        DVec3::from_array(c.position),
        DVec3::from_array(c.look_at),
        DVec3::from_array(c.up),
    );
    let forward = (look - pos).normalize();
    let left = up.cross(forward).normalize();
    Camera {
        name: "shot".into(),
        position: pos,
        left,
        up: forward.cross(left),
        forward,
        fov_degrees: c.fov,
        fov_axis: FovAxis::X,
        width: c.width,
        height: c.height,
        near: 1e-3,
        far: 1e7,
    }
}

/// The scene a validation render draws: the set or the Facade, plus the foreground.
pub(crate) fn render_scene(t: &TaskInput, p: &RenderParams, foreground: &Scene) -> Result<Scene> {
    Ok(match p.variant {
        Variant::Full => t.seq.set.with_objects_of(foreground),
        Variant::Facade => {
            let u = t
                .upstream
                .iter()
                .find(|u| u.kind == TaskKind::FacadeAsset)
                .ok_or_else(|| {
                    TaskError::Plan("a Facade render without a Facade upstream".into())
                })?;
            let a = asset::read_asset(&t.cache.output(&u.manifest.key, "asset"))?;
            let mut s = foreground.clone();
            s.facade = Some(FacadeInstance {
                asset: Arc::new(a),
                mode: p.mode,
            });
            s
        }
    })
}

pub(super) fn run(t: &TaskInput) -> Result<Outcome> {
    let p: RenderParams = params(t, t.params)?;
    let want = t.inputs.get(&InputRole::Foreground);
    let shot = t
        .seq
        .shots
        .iter()
        .find(|s| Some(&s.foreground_hash) == want)
        .ok_or_else(|| {
            TaskError::Plan("no shot of the sequence has this foreground any more".into())
        })?;
    let scene = render_scene(t, &p, &shot.foreground)?;
    let prepared = Prepared::at(&scene, camera_of(&p));
    // Two independent half-sample renders: their mean is the image, their difference
    // estimates its Monte Carlo noise (so the report can separate the Facade's bias).
    let spp = p.spp;
    let spp_a = Spp::new(spp.get().div_ceil(2)).expect("spp >= 1");
    let spp_b = Spp::new(spp.get() - spp_a.get());
    let half = |spp: Spp, seed: u64| {
        render::render(
            &prepared,
            &RenderSettings {
                spp,
                seed,
                threads: t.threads,
                ..Default::default()
            },
        )
    };
    let (a, mut stats) = half(spp_a, p.seed)?;
    let mut image = render::Image {
        window: a.window,
        rgba: a.rgba.clone(),
        z: a.z.clone(),
        albedo: None,
        normal: None,
    };
    if let Some(spp_b) = spp_b {
        let (b, sb) = half(spp_b, p.seed ^ 0x9e37_79b9_7f4a_7c15)?;
        let (wa, wb) = (
            spp_a.get() as f32 / spp.get() as f32,
            spp_b.get() as f32 / spp.get() as f32,
        );
        for (m, q) in image.rgba.iter_mut().zip(&b.rgba) {
            for c in 0..4 {
                m[c] = m[c] * wa + q[c] * wb;
            }
        }
        write_rgbaz(&t.out.join("half_b.exr"), b.window, &b.rgba, &b.z)?;
        stats.samples += sb.samples;
        stats.camera_rays += sb.camera_rays;
        stats.extension_rays += sb.extension_rays;
        stats.shadow_rays += sb.shadow_rays;
        stats.depth_rays += sb.depth_rays;
        stats.wall_seconds += sb.wall_seconds;
        stats.cpu_seconds += sb.cpu_seconds;
        stats.nonfinite_samples_dropped += sb.nonfinite_samples_dropped;
        stats.spp = spp;
    }
    write_rgbaz(&t.out.join("half_a.exr"), a.window, &a.rgba, &a.z)?;
    render::write_exr(&image, &t.out.join("image.exr"), false)?;
    write_json(&t.out.join("stats.json"), &stats)?;
    Ok(Outcome {
        rays: stats.total_rays(),
        memory_bytes: stats.bvh_memory_bytes + stats.texture_memory_bytes,
        pool_cpu_seconds: stats.cpu_seconds,
        log: format!("{stats}"),
    })
}
