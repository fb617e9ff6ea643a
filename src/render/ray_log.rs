//! A record of the render's bounce and shadow rays, in the order the render casts them,
//! for timing traversal alone on them (`bench_render --own-rays`): compiled only with
//! the `ray-log` feature.
//!
//! Why the render's own rays: random segments through the set's box (`bench_render
//! --traversal`) are not the rays a path tracer casts. Those start on surfaces, and in an
//! interior most shadow rays toward the sky are blocked (96% of the living room's against
//! a third of the segments), so the two traversals compared on segments and on these
//! rays rank differently.
//!
//! One lock per ray: record with one render thread, so that the order is the render's.

use glam::Vec3A;
use std::sync::Mutex;

/// A ray as the path loop cast it, in the geometry's local coordinates.
#[derive(Debug, Clone, Copy)]
pub struct LoggedRay {
    /// A shadow ray (any blocker), else a closest-hit ray.
    pub shadow: bool,
    pub origin: Vec3A,
    pub dir: Vec3A,
    pub tmin: f32,
    pub tmax: f32,
    /// The triangle the ray leaves (`Hit::slot`), which it skips.
    pub from: u32,
}

static LOG: Mutex<Vec<LoggedRay>> = Mutex::new(Vec::new());

pub(crate) fn record(shadow: bool, origin: Vec3A, dir: Vec3A, tmin: f32, tmax: f32, from: u32) {
    let ray = LoggedRay {
        shadow,
        origin,
        dir,
        tmin,
        tmax,
        from,
    };
    LOG.lock().unwrap_or_else(|e| e.into_inner()).push(ray);
}

/// The rays recorded since the last call, in order.
pub fn take() -> Vec<LoggedRay> {
    std::mem::take(&mut *LOG.lock().unwrap_or_else(|e| e.into_inner()))
}
