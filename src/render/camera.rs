//! The pinhole camera, in render-local (re-centred) coordinates: the camera sits at the
//! render origin, so primary rays start at exactly (0, 0, 0).

use crate::scene::{Camera, FovAxis};
use glam::Vec3A;

pub(crate) struct CameraRays {
    left: Vec3A,
    up: Vec3A,
    forward: Vec3A,
    tan_x: f32,
    tan_y: f32,
    /// 2 / width and 2 / height: film position to [-1, 1] without a division per ray.
    two_over_width: f32,
    two_over_height: f32,
    near: f32,
    far: f32,
    world_per_local: f32,
}

impl CameraRays {
    /// `scale` is the geometry's local units per world unit (see `Geometry::scale`).
    pub(crate) fn new(c: &Camera, scale: f64) -> Self {
        let (w, h) = (c.width as f64, c.height as f64);
        let t = (c.fov_degrees.to_radians() / 2.0).tan();
        let along_x = match c.fov_axis {
            FovAxis::X => true,
            FovAxis::Y => false,
            FovAxis::Smaller => w <= h,
        };
        let (tan_x, tan_y) = if along_x {
            (t, t * h / w)
        } else {
            (t * w / h, t)
        };
        CameraRays {
            left: Vec3A::from(c.left.as_vec3()),
            up: Vec3A::from(c.up.as_vec3()),
            forward: Vec3A::from(c.forward.as_vec3()),
            tan_x: tan_x as f32,
            tan_y: tan_y as f32,
            two_over_width: (2.0 / w) as f32,
            two_over_height: (2.0 / h) as f32,
            near: (c.near * scale) as f32,
            far: (c.far * scale) as f32,
            world_per_local: (1.0 / scale) as f32,
        }
    }

    /// The ray through the film point (x, y) in pixels (0..width, 0..height, row 0 at
    /// the top): its unit direction and the [tmin, tmax] that clip it to [near, far]
    /// along the view axis.
    #[inline]
    pub(crate) fn ray(&self, x: f32, y: f32) -> (Vec3A, f32, f32) {
        let sx = (x * self.two_over_width - 1.0) * self.tan_x;
        let sy = (1.0 - y * self.two_over_height) * self.tan_y;
        let v = self.forward - self.left * sx + self.up * sy;
        // |v| / (v . forward) = 1 / cos(angle to the view axis): one division for both
        // clip distances and one for the unit direction.
        let len = v.length();
        let d = v * (1.0 / len);
        let per_axis = len / v.dot(self.forward);
        (d, self.near * per_axis, self.far * per_axis)
    }

    /// World distance along the view axis of a point at local `t` along unit direction `d`.
    #[inline]
    pub(crate) fn depth(&self, d: Vec3A, t: f32) -> f32 {
        t * d.dot(self.forward) * self.world_per_local
    }
}
