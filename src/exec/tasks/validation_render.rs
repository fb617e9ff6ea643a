//! validation_render: one validated frame of a shot, with the full set (the reference)
//! or with its Facade, rendered in rounds until its own noise meets the target its
//! parameters carry ([`Convergence`]). Every round renders two independent halves (their
//! mean is the image, their difference estimates its noise; `estimate` explains). Writes
//! `image.exr`, `half_a.exr`, `half_b.exr`, for a reference `denominator.exr` (a third
//! independent stream, the bias's relMSE denominator), `mask.exr` (the pixels measured) and
//! `convergence.json` (deterministic: rounds, samples, noise); its CPU time, split into a
//! fixed and a per-sample part, goes into the cache manifest.

use super::{Outcome, Result, TaskError, TaskInput, write_json, write_mask, write_rgbaz};
use crate::asset;
use crate::estimate::{self, Halves};
use crate::exr_io::Window;
use crate::plan::{CameraParams, InputRole, Measured, Variant};
use crate::render::{self, Prepared, Rect, RenderCost, RenderSettings};
use crate::scene::{Camera, FacadeInstance, FovAxis, Scene};
use crate::settings::{Convergence, MaxDepth, Spp};
use glam::DVec3;
use serde::{Deserialize, Serialize};
use std::sync::Arc;

/// The camera of a validation render or a production frame.
pub(crate) fn camera_of(c: &CameraParams) -> Camera {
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

/// The scene a render draws: the set or the Facade (in `mode`), plus the foreground.
pub(crate) fn render_scene(
    t: &TaskInput,
    variant: Variant,
    mode: crate::scene::FacadeMode,
    foreground: &Scene,
) -> Result<Scene> {
    Ok(match variant {
        Variant::Full => t.scene(InputRole::Set)?.with_objects_of(foreground),
        Variant::Facade => {
            let u = t
                .upstream
                .iter()
                .find(|u| u.kind.outputs_asset())
                .ok_or_else(|| {
                    TaskError::Plan("a Facade render without a Facade upstream".into())
                })?;
            let a = asset::read_asset(&t.cache.output(&u.manifest.key, "asset"))?;
            let mut s = foreground.clone();
            s.facade = Some(FacadeInstance {
                asset: Arc::new(a),
                mode,
            });
            s
        }
    })
}

/// The foreground the task renders.
pub(super) fn foreground_of(t: &TaskInput) -> Result<Arc<Scene>> {
    t.scene(InputRole::Foreground)
}

/// One round of a convergent render: samples per pixel reached (both halves) and the
/// noise of the mean image then.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub(super) struct Round {
    pub spp: u32,
    pub noise_relmse: f64,
}

/// `convergence.json`: how far the render went and why it stopped.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub(super) struct ConvergenceRecord {
    pub target: Convergence,
    pub rounds: Vec<Round>,
    /// Samples per pixel of the measured pixels (both halves together); the rest of the
    /// frame has the first round's.
    pub spp: u32,
    /// The rectangle later rounds rendered: the measured pixels' bounds.
    pub measured_rect: [u32; 4],
    /// Noise (relMSE against its own expectation) of the image over the measured pixels.
    pub noise_relmse: f64,
    /// Whether the noise met the target (false: `max_spp` came first).
    pub converged: bool,
    pub measured_pixels: usize,
    pub rays: u64,
    pub nonfinite_samples_dropped: u64,
}

/// Where the foreground covers a pixel entirely: what `lighting` mode measures (the
/// Facade render shows nothing else). From the foreground alone, camera rays only, so a
/// shot's reference and its Facade renders measure the same pixels.
fn foreground_pixels(foreground: &Scene, camera: &Camera, threads: usize) -> Result<Vec<bool>> {
    let prepared = Prepared::at(foreground, camera.clone());
    let (img, _) = render::render(
        &prepared,
        &RenderSettings {
            spp: Spp::new(16).expect("16 > 0"),
            seed: 0,
            max_depth: MaxDepth::Segments(std::num::NonZeroU32::MIN),
            threads,
            ..Default::default()
        },
    )?;
    Ok(img.rgba.iter().map(|p| p[3] >= 0.999).collect())
}

/// A stream of samples for round `round`, half `half`: disjoint from every other's.
fn round_seed(seed: u64, round: u32, half: u32) -> u64 {
    let mut bytes = [0u8; 16];
    bytes[..8].copy_from_slice(&seed.to_le_bytes());
    bytes[8..12].copy_from_slice(&round.to_le_bytes());
    bytes[12..].copy_from_slice(&half.to_le_bytes());
    let h = crate::hash::sha256(&bytes);
    u64::from_le_bytes(h[..8].try_into().expect("8 bytes"))
}

/// Sums of samples per pixel and channel over rounds, and each pixel's sample count
/// (rounds after the first render only the measured pixels' rectangle).
struct Sum {
    width: u32,
    rgba: Vec<[f64; 4]>,
    spp: Vec<u32>,
}

impl Sum {
    fn add(&mut self, tile: Rect, mean: &[[f32; 4]], spp: u32) {
        for (k, m) in mean.iter().enumerate() {
            let (x, y) = (
                tile.x + k as u32 % tile.width,
                tile.y + k as u32 / tile.width,
            );
            let i = (y * self.width + x) as usize;
            for (s, v) in self.rgba[i].iter_mut().zip(m) {
                *s += *v as f64 * spp as f64;
            }
            self.spp[i] += spp;
        }
    }

    fn mean(&self) -> Vec<[f32; 4]> {
        self.rgba
            .iter()
            .zip(&self.spp)
            .map(|(s, &n)| [0, 1, 2, 3].map(|c| (s[c] / n.max(1) as f64) as f32))
            .collect()
    }
}

/// The smallest rectangle holding every measured pixel (the whole frame if none is).
fn measured_rect(mask: &[bool], width: u32, height: u32) -> Rect {
    let (mut x0, mut y0, mut x1, mut y1) = (width, height, 0, 0);
    for (i, _) in mask.iter().enumerate().filter(|(_, m)| **m) {
        let (x, y) = (i as u32 % width, i as u32 / width);
        (x0, y0, x1, y1) = (x0.min(x), y0.min(y), x1.max(x), y1.max(y));
    }
    if x1 < x0 {
        return Rect {
            x: 0,
            y: 0,
            width,
            height,
        };
    }
    Rect {
        x: x0,
        y: y0,
        width: x1 - x0 + 1,
        height: y1 - y0 + 1,
    }
}

pub(super) fn run(t: &TaskInput) -> Result<Outcome> {
    let p = t.params.render()?;
    let foreground = foreground_of(t)?;
    let camera = camera_of(&p.camera);
    let cpu = crate::cpu_time::thread_cpu_seconds();
    let scene = render_scene(t, p.variant, p.mode, &foreground)?;
    let prepared = Prepared::at(&scene, camera.clone());
    let prepare_cpu_s = crate::cpu_time::thread_cpu_seconds() - cpu;
    let mask = match p.measured {
        Measured::Frame => vec![true; (camera.width * camera.height) as usize],
        Measured::Foreground => foreground_pixels(&foreground, &camera, t.threads)?,
    };

    let c = p.convergence;
    // Each half gets at most half the cap (an odd cap is rounded down; at least 1 each).
    let max_half = (c.max_spp.get() / 2).max(1);
    let pixels = mask.len();
    let (width, height) = (camera.width, camera.height);
    let whole = Rect {
        x: 0,
        y: 0,
        width,
        height,
    };
    // The first round renders the whole frame (the report's pictures, and a cost per
    // sample that holds for whole production frames); later rounds only the rectangle
    // of the pixels measured, all that the noise target is about.
    let measured = measured_rect(&mask, width, height);
    // Halves a and b; a reference also renders a third stream, c, as the bias's relMSE
    // denominator: it must be independent of the halves (`estimate` says why).
    let streams = match p.variant {
        Variant::Full => 3,
        Variant::Facade => 2,
    };
    let mut sums: Vec<Sum> = (0..streams)
        .map(|_| Sum {
            width,
            rgba: vec![[0.0; 4]; pixels],
            spp: vec![0; pixels],
        })
        .collect();
    let mut first = None;
    let (mut rounds, mut cost, mut rays, mut dropped, mut memory_bytes) =
        (Vec::new(), RenderCost::default(), 0, 0, 0);
    cost.prepare_cpu_s = prepare_cpu_s;
    cost.pixels = pixels as u64;
    let mut measuring_cpu_s = 0.0;
    let mut spp = 0;
    let mut per_half = (c.first_spp.get() / 2).clamp(1, max_half);
    let (halves, noise, converged) = loop {
        let round = rounds.len() as u32;
        let tile = if round == 0 { whole } else { measured };
        for (h, sum) in sums.iter_mut().enumerate() {
            let (img, stats) = render::render(
                &prepared,
                &RenderSettings {
                    spp: Spp::new(per_half).expect("at least one sample per round"),
                    seed: round_seed(p.seed, round, h as u32),
                    threads: t.threads,
                    tile: Some(tile),
                    ..Default::default()
                },
            )?;
            sum.add(tile, &img.rgba, per_half);
            // The cost model counts the halves' whole-frame round: a production frame
            // renders no third stream.
            if round == 0 && h < 2 {
                cost.render_cpu_s += stats.cpu_seconds;
                cost.samples += stats.samples;
            } else {
                measuring_cpu_s += stats.cpu_seconds;
            }
            rays += stats.total_rays();
            dropped += stats.nonfinite_samples_dropped;
            memory_bytes = stats.bvh_memory_bytes + stats.texture_memory_bytes;
            if first.is_none() {
                first = Some((img.window, img.z));
            }
        }
        let (a, b) = (sums[0].mean(), sums[1].mean());
        let halves = Halves { a: &a, b: &b };
        let noise = estimate::noise_relmse(halves, halves, &mask);
        spp += per_half;
        rounds.push(Round {
            spp: 2 * spp,
            noise_relmse: noise,
        });
        if noise <= c.noise_target || spp >= max_half {
            let converged = noise <= c.noise_target;
            break ((a, b), noise, converged);
        }
        // Noise falls as 1/spp: aim a little past the target, and grow by at least half
        // so a near miss does not take many small rounds.
        let aim = (spp as f64 * noise / c.noise_target * 1.1).ceil();
        let next = aim.max((spp + spp.div_ceil(2)) as f64).min(max_half as f64) as u32;
        per_half = next - spp;
    };
    let (_, z) = first.expect("at least one round");
    let window = Window {
        x: 0,
        y: 0,
        width,
        height,
        full_width: width,
        full_height: height,
    };
    let (a, b) = &halves;
    let image = Halves { a, b }.image();
    write_rgbaz(&t.out.join("half_a.exr"), window, a, &z)?;
    write_rgbaz(&t.out.join("half_b.exr"), window, b, &z)?;
    write_rgbaz(&t.out.join("image.exr"), window, &image, &z)?;
    if let Some(c) = sums.get(2) {
        write_rgbaz(&t.out.join("denominator.exr"), window, &c.mean(), &z)?;
    }
    write_mask(&t.out.join("mask.exr"), window, &mask)?;
    let record = ConvergenceRecord {
        target: c,
        spp: rounds.last().map_or(0, |r| r.spp),
        measured_rect: [measured.x, measured.y, measured.width, measured.height],
        rounds,
        noise_relmse: noise,
        converged,
        measured_pixels: mask.iter().filter(|m| **m).count(),
        rays,
        nonfinite_samples_dropped: dropped,
    };
    write_json(&t.out.join("convergence.json"), &record)?;
    Ok(Outcome {
        rays,
        memory_bytes,
        pool_cpu_seconds: cost.render_cpu_s + measuring_cpu_s,
        log: format!(
            "{} spp in {} rounds, noise {:.2e} (target {:.2e}{})",
            record.spp,
            record.rounds.len(),
            noise,
            c.noise_target,
            if converged {
                ""
            } else {
                ", not reached by max_spp"
            }
        ),
        render_cost: Some(cost),
    })
}
