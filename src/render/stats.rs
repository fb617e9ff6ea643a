//! What a render did and what it cost, printed with `--stats` and written as JSON.

use super::Rect;
use crate::settings::{MaxDepth, Spp};
use serde::Serialize;
use std::fmt;

/// Where a measurement render's CPU time went, to project it to other settings: a fixed
/// part per frame and a part per camera sample. Timings vary from run to run, so they
/// go in the task's cache manifest, never into its outputs (outputs are byte-for-byte
/// deterministic).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, serde::Deserialize)]
pub struct RenderCost {
    /// CPU seconds making the scene ready for the camera: assembling it, building its
    /// BVH and light tables.
    pub prepare_cpu_s: f64,
    /// CPU seconds tracing camera samples (every round, both halves).
    pub render_cpu_s: f64,
    /// Camera samples traced (pixels x spp).
    pub samples: u64,
    /// Pixels of the image.
    pub pixels: u64,
}

impl RenderCost {
    /// CPU seconds per camera sample.
    pub fn per_sample_s(&self) -> f64 {
        self.render_cpu_s / self.samples.max(1) as f64
    }
}

#[derive(Debug, Clone, Serialize)]
pub struct RenderStats {
    pub camera: String,
    pub resolution: [u32; 2],
    pub tile: Rect,
    /// Written as an integer.
    pub spp: Spp,
    pub seed: u64,
    /// Written as Mitsuba's integer (-1: unbounded).
    pub max_depth: MaxDepth,
    pub threads: usize,
    /// Camera samples taken (pixels x spp).
    pub samples: u64,
    /// Samples whose radiance came out NaN or infinite: left out of their pixel's mean.
    pub nonfinite_samples_dropped: u64,
    pub camera_rays: u64,
    /// Bounce rays after the camera ray.
    pub extension_rays: u64,
    /// Occlusion rays of next-event estimation.
    pub shadow_rays: u64,
    /// One ray per pixel through its centre for the Z channel.
    pub depth_rays: u64,
    pub wall_seconds: f64,
    /// CPU time of the threads while they rendered this image (per-thread clocks).
    pub cpu_seconds: f64,
    pub triangles: u64,
    pub bvh_build_seconds: f64,
    /// Bytes of BVH nodes plus per-triangle data.
    pub bvh_memory_bytes: u64,
    /// Bytes of textures the render holds: the environment map (as loaded, and as its
    /// light samples it), Facade faces, material textures.
    pub texture_memory_bytes: u64,
    pub warnings: Vec<String>,
}

impl RenderStats {
    pub fn total_rays(&self) -> u64 {
        self.camera_rays + self.extension_rays + self.shadow_rays + self.depth_rays
    }

    pub fn samples_per_second(&self) -> f64 {
        self.samples as f64 / self.wall_seconds.max(1e-9)
    }

    pub fn rays_per_second(&self) -> f64 {
        self.total_rays() as f64 / self.wall_seconds.max(1e-9)
    }
}

impl fmt::Display for RenderStats {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let t = &self.tile;
        writeln!(
            f,
            "camera           {} ({}x{}), tile {},{},{},{}",
            self.camera, self.resolution[0], self.resolution[1], t.x, t.y, t.width, t.height
        )?;
        writeln!(
            f,
            "samples          {} ({} spp, seed {}, max depth {})",
            self.samples, self.spp, self.seed, self.max_depth
        )?;
        writeln!(
            f,
            "rays             {} camera, {} extension, {} shadow, {} depth",
            self.camera_rays, self.extension_rays, self.shadow_rays, self.depth_rays
        )?;
        writeln!(
            f,
            "time             {:.3} s wall, {:.3} s CPU on {} threads",
            self.wall_seconds, self.cpu_seconds, self.threads
        )?;
        writeln!(
            f,
            "throughput       {:.3} M samples/s, {:.3} M rays/s",
            self.samples_per_second() / 1e6,
            self.rays_per_second() / 1e6
        )?;
        writeln!(
            f,
            "bvh              {} triangles, built in {:.3} s, {:.1} MiB",
            self.triangles,
            self.bvh_build_seconds,
            self.bvh_memory_bytes as f64 / (1024.0 * 1024.0)
        )?;
        writeln!(
            f,
            "textures         {:.1} MiB",
            self.texture_memory_bytes as f64 / (1024.0 * 1024.0)
        )?;
        write!(
            f,
            "non-finite       {} samples dropped",
            self.nonfinite_samples_dropped
        )
    }
}
