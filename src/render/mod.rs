//! The renderer: scene + settings -> image of radiance, alpha and depth, with statistics.
//!
//! Determinism: each sample's random stream depends only on (pixel, sample index, seed),
//! pixels are independent, and each pixel's samples are summed in order, so any region
//! of the image renders to the same bits whatever the tiling or the thread count.

pub(crate) mod camera;
pub(crate) mod distribution;
mod duplicates;
pub(crate) mod facade_light;
pub mod geometry;
pub(crate) mod integrator;
mod light_tree;
pub(crate) mod lights;
mod memory;
#[cfg(feature = "ray-log")]
pub mod ray_log;
pub mod sampler;
pub(crate) mod stats;
pub(crate) mod surface;
mod traversal;

use crate::error::{Culprit, IoContext, IoError, IoOp};
use crate::exr_io::{self, ChannelSamples, OutChannel, Window};
use crate::scene::Scene;
use crate::settings::{MaxDepth, Spp};
use camera::CameraRays;
use geometry::Geometry;
use glam::Vec3A;
use integrator::{CameraRay, PathSample, RayCounts, SceneView, trace};
use lights::Lights;
use rayon::prelude::*;
use sampler::Rng;
pub use stats::{RenderCost, RenderStats};
use std::path::{Path, PathBuf};
use std::time::Instant;
use traversal::PACKET;

/// Why a render could not be set up or written.
#[derive(Debug, thiserror::Error)]
pub enum RenderError {
    #[error("the scene has no camera `{name}`; it has: {}", known.join(", "))]
    NoSuchCamera { name: String, known: Vec<String> },
    /// Located at the top of the file: the mapping that lacks `cameras:`.
    #[error("{}:1:1: the scene defines no camera (add one under `cameras:`)", scene.display())]
    NoCamera { scene: PathBuf },
    #[error("{},{},{},{} is not a non-empty rectangle inside the {width}x{height} image", tile.x, tile.y, tile.width, tile.height)]
    TileOutside { tile: Rect, width: u32, height: u32 },
    #[error("cannot start render threads: {0}")]
    Threads(#[source] rayon::ThreadPoolBuildError),
    #[error(transparent)]
    Io(#[from] IoError),
}

impl RenderError {
    pub(crate) fn culprit(&self) -> Culprit {
        match self {
            RenderError::NoSuchCamera { .. }
            | RenderError::NoCamera { .. }
            | RenderError::TileOutside { .. } => Culprit::Input,
            RenderError::Threads(_) | RenderError::Io(_) => Culprit::Machine,
        }
    }
}

/// A rectangle of the image, in pixels of the full image.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub struct Rect {
    pub x: u32,
    pub y: u32,
    pub width: u32,
    pub height: u32,
}

/// Optional outputs beyond RGBA and Z.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Aovs {
    pub albedo: bool,
    pub normal: bool,
}

#[derive(Debug, Clone)]
pub struct RenderSettings {
    /// Camera name; `None` takes the scene's first camera.
    pub camera: Option<String>,
    pub spp: Spp,
    pub seed: u64,
    /// Mitsuba's meaning: 1 emitters only, 2 direct light, ...
    pub max_depth: MaxDepth,
    /// Render only this rectangle; `None` renders the whole image.
    pub tile: Option<Rect>,
    /// Worker threads; 0 uses all cores.
    pub threads: usize,
    pub aovs: Aovs,
}

impl Default for RenderSettings {
    fn default() -> Self {
        RenderSettings {
            camera: None,
            spp: Spp::new(16).expect("16 > 0"),
            seed: 0,
            max_depth: MaxDepth::Unbounded,
            tile: None,
            threads: 0,
            aovs: Aovs::default(),
        }
    }
}

/// A rendered region: row-major, top row first.
pub struct Image {
    /// The region and the full image it belongs to.
    pub window: Window,
    /// Linear RGB radiance and alpha (fraction of samples whose camera ray hit a surface).
    pub rgba: Vec<[f32; 4]>,
    /// Distance along the camera's forward axis to the surface seen through the pixel
    /// centre; +inf where that ray escapes.
    pub z: Vec<f32>,
    pub albedo: Option<Vec<[f32; 3]>>,
    pub normal: Option<Vec<[f32; 3]>>,
}

/// Everything a render needs that does not depend on the pixels: built once, reusable
/// for many tiles of the same camera.
pub struct Prepared<'s> {
    pub scene: &'s Scene,
    /// The camera rendered. Another camera at the same position may replace it (the six
    /// faces of a capture rig share one BVH this way).
    pub camera: crate::scene::Camera,
    /// Shared: renders of one scene from one position may reuse one build
    /// ([`Prepared::with_geometry`]).
    pub geometry: std::sync::Arc<Geometry>,
    /// The scene's Facade, if it has one, in the same local frame as `geometry`.
    pub facade: Option<Geometry>,
    pub lights: Lights,
}

impl<'s> Prepared<'s> {
    pub fn new(scene: &'s Scene, camera: Option<&str>) -> Result<Self, RenderError> {
        let camera = match camera {
            Some(name) => scene
                .camera(name)
                .ok_or_else(|| RenderError::NoSuchCamera {
                    name: name.to_string(),
                    known: scene.cameras.iter().map(|c| c.name.clone()).collect(),
                })?,
            None => scene.cameras.first().ok_or_else(|| RenderError::NoCamera {
                scene: scene.source.clone(),
            })?,
        };
        Ok(Self::at(scene, camera.clone()))
    }

    /// Prepares `scene` for an explicit camera (not necessarily one of the scene's).
    pub(crate) fn at(scene: &'s Scene, camera: crate::scene::Camera) -> Self {
        // Re-centre on the camera: its rays start at the origin, where f32 is densest.
        let geometry = std::sync::Arc::new(Geometry::build(scene, camera.position));
        Self::with_geometry(scene, camera, geometry)
    }

    /// `at`, with `scene`'s geometry already built at the camera's position
    /// (`Geometry::build(scene, camera.position)`, which is a function of the two alone):
    /// the tiles of a capture render one set from one point and can share one build.
    ///
    /// # Panics
    /// If `geometry` was built for another position.
    pub(crate) fn with_geometry(
        scene: &'s Scene,
        camera: crate::scene::Camera,
        geometry: std::sync::Arc<Geometry>,
    ) -> Self {
        assert_eq!(
            geometry.origin, camera.position,
            "geometry built for another position"
        );
        let facade = scene
            .facade
            .as_ref()
            .map(|f| Geometry::build_facade(&f.asset, camera.position, geometry.scale));
        let lights = Lights::build(scene, &geometry, facade.as_ref());
        Prepared {
            scene,
            camera,
            geometry,
            facade,
            lights,
        }
    }
}

/// Texture memory of a scene: RGB f32 texels of its environment map and Facade faces,
/// and its materials' textures.
fn texture_bytes(scene: &Scene) -> u64 {
    let env = match &scene.environment {
        Some(crate::scene::Environment::Map(m)) => m.texels.len(),
        _ => 0,
    };
    let facade = scene
        .facade
        .as_ref()
        .map_or(0, |f| f.asset.radiance.iter().map(|r| r.len()).sum());
    let materials: usize = scene.textures.iter().map(|t| t.memory_bytes()).sum();
    ((env + facade) * 12 + materials) as u64
}

pub(crate) fn check_tile(tile: Rect, width: u32, height: u32) -> Result<(), RenderError> {
    if tile.width == 0
        || tile.height == 0
        || tile.x as u64 + tile.width as u64 > width as u64
        || tile.y as u64 + tile.height as u64 > height as u64
    {
        return Err(RenderError::TileOutside {
            tile,
            width,
            height,
        });
    }
    Ok(())
}

/// Renders with settings already checked. Returns the image and its statistics.
pub fn render(
    prepared: &Prepared,
    settings: &RenderSettings,
) -> Result<(Image, RenderStats), RenderError> {
    render_with_progress(prepared, settings, &|_| {})
}

/// As [`render`], calling `on_rows(k)` as each batch of `k` rows finishes (from worker
/// threads, in no particular order): for progress bars.
pub(crate) fn render_with_progress(
    prepared: &Prepared,
    settings: &RenderSettings,
    on_rows: &(dyn Fn(u64) + Sync),
) -> Result<(Image, RenderStats), RenderError> {
    let cam = &prepared.camera;
    let tile = settings.tile.unwrap_or(Rect {
        x: 0,
        y: 0,
        width: cam.width,
        height: cam.height,
    });
    check_tile(tile, cam.width, cam.height)?;
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(settings.threads)
        .build()
        .map_err(RenderError::Threads)?;
    let threads = pool.current_num_threads();

    let wall = Instant::now();
    let view = SceneView::new(prepared);
    let rays_gen = CameraRays::new(cam, prepared.geometry.scale);
    // CPU time is summed per row from each thread's own clock, so a render's cost is
    // its own even when other work shares the process (the orchestrator's workers).
    let rows: Vec<(RowOut, RayCounts, u64, f64)> = pool.install(|| {
        (tile.y..tile.y + tile.height)
            .into_par_iter()
            .map(|y| {
                let t0 = crate::cpu_time::thread_cpu_seconds();
                let (row, rays, dropped) = render_row(&view, &rays_gen, settings, tile, y);
                on_rows(1);
                (
                    row,
                    rays,
                    dropped,
                    crate::cpu_time::thread_cpu_seconds() - t0,
                )
            })
            .collect()
    });
    let wall_seconds = wall.elapsed().as_secs_f64();
    let cpu_seconds: f64 = rows.iter().map(|r| r.3).sum();

    let n = (tile.width * tile.height) as usize;
    let mut image = Image {
        window: Window {
            x: tile.x,
            y: tile.y,
            width: tile.width,
            height: tile.height,
            full_width: cam.width,
            full_height: cam.height,
        },
        rgba: Vec::with_capacity(n),
        z: Vec::with_capacity(n),
        albedo: settings.aovs.albedo.then(|| Vec::with_capacity(n)),
        normal: settings.aovs.normal.then(|| Vec::with_capacity(n)),
    };
    let mut rays = RayCounts::default();
    let mut dropped = 0;
    for (row, r, d, _) in rows {
        image.rgba.extend(row.rgba);
        image.z.extend(row.z);
        if let Some(a) = image.albedo.as_mut() {
            a.extend(row.albedo);
        }
        if let Some(a) = image.normal.as_mut() {
            a.extend(row.normal);
        }
        rays += r;
        dropped += d;
    }
    let stats = RenderStats {
        camera: cam.name.clone(),
        resolution: [cam.width, cam.height],
        tile,
        spp: settings.spp,
        seed: settings.seed,
        max_depth: settings.max_depth,
        threads,
        samples: n as u64 * settings.spp.get() as u64,
        nonfinite_samples_dropped: dropped,
        camera_rays: rays.camera,
        extension_rays: rays.extension,
        shadow_rays: rays.shadow,
        depth_rays: n as u64,
        wall_seconds,
        cpu_seconds,
        triangles: (prepared.geometry.triangle_count()
            + prepared.facade.as_ref().map_or(0, |f| f.triangle_count())) as u64,
        bvh_build_seconds: prepared.geometry.build_seconds,
        bvh_memory_bytes: (prepared.geometry.memory_bytes()
            + prepared.facade.as_ref().map_or(0, |f| f.memory_bytes()))
            as u64,
        texture_memory_bytes: texture_bytes(prepared.scene)
            + prepared.lights.environment_memory_bytes() as u64,
        warnings: prepared.scene.warnings.clone(),
    };
    Ok((image, stats))
}

#[derive(Default)]
struct RowOut {
    rgba: Vec<[f32; 4]>,
    z: Vec<f32>,
    albedo: Vec<[f32; 3]>,
    normal: Vec<[f32; 3]>,
}

fn render_row(
    view: &SceneView,
    cam: &CameraRays,
    s: &RenderSettings,
    tile: Rect,
    y: u32,
) -> (RowOut, RayCounts, u64) {
    let mut out = RowOut::default();
    let mut rays = RayCounts::default();
    let mut dropped = 0u64;
    let spp = s.spp.get();
    let mut rngs = Vec::with_capacity(PACKET);
    let mut cameras = Vec::with_capacity(PACKET);
    for x in tile.x..tile.x + tile.width {
        let mut sum = [0f64; 3];
        let mut hits = 0u32;
        let mut kept = 0u32;
        let mut albedo = Vec3A::ZERO;
        let mut normal = Vec3A::ZERO;
        let mut add = |p: PathSample| {
            hits += p.hit as u32;
            albedo += p.albedo;
            normal += p.normal;
            if p.radiance.is_finite() {
                kept += 1;
                sum[0] += p.radiance.x as f64;
                sum[1] += p.radiance.y as f64;
                sum[2] += p.radiance.z as f64;
            } else {
                dropped += 1;
            }
        };
        let camera_ray = |i: u32| {
            let mut rng = Rng::for_sample(x, y, i, s.seed);
            let (fx, fy) = (x as f32 + rng.next_f32(), y as f32 + rng.next_f32());
            let (d, tmin, tmax) = cam.ray(fx, fy);
            let camera = CameraRay::draw(view, &mut rng, d, tmin, tmax);
            (rng, camera)
        };
        // The pixel's camera rays a packet at a time (`SceneView::intersect_camera`), their
        // paths then one by one, in sample order.
        let mut first = 0;
        while first < spp {
            let n = (spp - first).min(PACKET as u32);
            rngs.clear();
            cameras.clear();
            for i in first..first + n {
                let (rng, camera) = camera_ray(i);
                rngs.push(rng);
                cameras.push(camera);
            }
            first += n;
            view.intersect_camera(&cameras, |k, found| {
                add(trace(
                    view,
                    &mut rngs[k],
                    &cameras[k],
                    found,
                    s.max_depth,
                    &mut rays,
                ));
            });
        }
        let inv = if kept > 0 { 1.0 / kept as f64 } else { 0.0 };
        out.rgba.push([
            (sum[0] * inv) as f32,
            (sum[1] * inv) as f32,
            (sum[2] * inv) as f32,
            hits as f32 / spp as f32,
        ]);
        if s.aovs.albedo {
            out.albedo.push((albedo / spp as f32).to_array());
        }
        if s.aovs.normal {
            out.normal.push(normal.normalize_or_zero().to_array());
        }
        // Depth through the pixel centre: one deterministic ray, so Z is exact and the
        // same for any spp (what a Facade bake re-projects).
        let (d, tmin, tmax) = cam.ray(x as f32 + 0.5, y as f32 + 0.5);
        let z = view
            .intersect(
                Vec3A::ZERO,
                d,
                tmin,
                tmax,
                geometry::NO_INDEX,
                surface::MaskDraw::Threshold,
            )
            .map_or(f32::INFINITY, |h| cam.depth(d, h.t));
        out.z.push(z);
    }
    (out, rays, dropped)
}

/// Writes R, G, B, A (f32, or half if `half`), Z (always f32) and any AOVs to `path`.
/// Returns how many values were too large for half floats (written as +inf).
pub(crate) fn write_exr(image: &Image, path: &Path, half: bool) -> Result<u64, RenderError> {
    let mut overflow = 0u64;
    let color = |c: usize, overflow: &mut u64| -> ChannelSamples {
        let v: Vec<f32> = image.rgba.iter().map(|p| p[c]).collect();
        if half {
            *overflow += v.iter().filter(|x| x.abs() > 65504.0).count() as u64;
            ChannelSamples::F16(v)
        } else {
            ChannelSamples::F32(v)
        }
    };
    let mut channels = vec![
        OutChannel {
            name: "R".into(),
            samples: color(0, &mut overflow),
        },
        OutChannel {
            name: "G".into(),
            samples: color(1, &mut overflow),
        },
        OutChannel {
            name: "B".into(),
            samples: color(2, &mut overflow),
        },
        OutChannel {
            name: "A".into(),
            samples: color(3, &mut overflow),
        },
        OutChannel {
            name: "Z".into(),
            samples: ChannelSamples::F32(image.z.clone()),
        },
    ];
    for (prefix, aov) in [("albedo", &image.albedo), ("normal", &image.normal)] {
        if let Some(v) = aov {
            let names = if prefix == "albedo" {
                ["R", "G", "B"]
            } else {
                ["X", "Y", "Z"]
            };
            for (c, suffix) in names.iter().enumerate() {
                channels.push(OutChannel {
                    name: format!("{prefix}.{suffix}"),
                    samples: ChannelSamples::F32(v.iter().map(|p| p[c]).collect()),
                });
            }
        }
    }
    exr_io::write(path, image.window, channels).io(IoOp::Write, path)?;
    Ok(overflow)
}
