//! The cube map a Facade is captured into: six axis-aligned 90-degree faces seen from one
//! point, their frames, the grid of pixel corners and the projection onto a face. Pure
//! geometry: the renderer camera of a face is built by `facade::capture::camera`.
//!
//! Faces in the OpenEXR/RenderMan cube-map order +X, -X, +Y, -Y, +Z, -Z. Each looks down
//! its axis; image x grows to the right (right = forward x up), row 0 is at the top:
//!
//! | face | forward | up | right |
//! | ---- | ------- | -- | ----- |
//! | `px` | +X | +Y | +Z |
//! | `nx` | -X | +Y | -Z |
//! | `py` | +Y | -Z | -X |
//! | `ny` | -Y | +Z | -X |
//! | `pz` | +Z | +Y | -X |
//! | `nz` | -Z | +Y | +X |
//!
//! Pixel (x, y) of a face of resolution R covers the square of the cube face
//! `forward + s right + t up` with s in [2x/R - 1, 2(x+1)/R - 1] and t in
//! [1 - 2(y+1)/R, 1 - 2y/R]. Corner (i, j) of the pixel grid (0 <= i, j <= R) is the cube
//! point with s = c(i), t = -c(j), c(k) = (2k - R) / R. Every component of a corner's cube
//! point is exactly +-1, +-c(i) or +-c(j), so the two faces that share an edge compute
//! bit-identical directions for its corners: the same rays, the same depths, no cracks.

use glam::DVec3;
use serde::{Deserialize, Deserializer, Serialize, Serializer};
use std::fmt;

#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Face {
    PX,
    NX,
    PY,
    NY,
    PZ,
    NZ,
}

impl Face {
    pub const ALL: [Face; 6] = [Face::PX, Face::NX, Face::PY, Face::NY, Face::PZ, Face::NZ];

    /// Short name used in file names: px, nx, py, ny, pz, nz.
    pub fn name(self) -> &'static str {
        match self {
            Face::PX => "px",
            Face::NX => "nx",
            Face::PY => "py",
            Face::NY => "ny",
            Face::PZ => "pz",
            Face::NZ => "nz",
        }
    }

    pub(crate) fn from_name(s: &str) -> Option<Face> {
        Face::ALL.into_iter().find(|f| f.name() == s)
    }

    pub(crate) fn index(self) -> usize {
        self as usize
    }

    /// (forward, up, right) unit vectors; right = forward x up.
    pub(crate) fn frame(self) -> (DVec3, DVec3, DVec3) {
        let (f, u) = match self {
            Face::PX => (DVec3::X, DVec3::Y),
            Face::NX => (DVec3::NEG_X, DVec3::Y),
            Face::PY => (DVec3::Y, DVec3::NEG_Z),
            Face::NY => (DVec3::NEG_Y, DVec3::Z),
            Face::PZ => (DVec3::Z, DVec3::Y),
            Face::NZ => (DVec3::NEG_Z, DVec3::Y),
        };
        (f, u, f.cross(u))
    }
}

impl fmt::Display for Face {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.pad(self.name())
    }
}

// Written as its short name (`px`), in task parameters and manifests.
impl Serialize for Face {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(self.name())
    }
}

impl<'de> Deserialize<'de> for Face {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let name = String::deserialize(d)?;
        Face::from_name(&name).ok_or_else(|| {
            serde::de::Error::custom(format!(
                "expected a face (px, nx, py, ny, pz, nz), found `{name}`"
            ))
        })
    }
}

/// c(k) = (2k - R) / R: the cube-face coordinate of grid line k, odd-symmetric
/// (c(R - k) == -c(k) exactly) so shared edges agree bit for bit.
#[inline]
pub(crate) fn grid_coordinate(k: u32, resolution: u32) -> f64 {
    (2.0 * k as f64 - resolution as f64) / resolution as f64
}

/// The cube point (forward component 1) of corner (i, j) of a face's pixel grid. A point
/// at axis depth z along it is `capture point + cube_point * z`.
#[inline]
pub(crate) fn corner_cube_point(face: Face, i: u32, j: u32, resolution: u32) -> DVec3 {
    let (f, u, r) = face.frame();
    f + r * grid_coordinate(i, resolution) - u * grid_coordinate(j, resolution)
}

/// Where a point (relative to the capture point) lands in a face's image, in pixels
/// (x right, y down), and its axis depth. None if it is not in front of the face.
pub fn project(face: Face, q: DVec3, resolution: u32) -> Option<(f64, f64, f64)> {
    let (f, u, r) = face.frame();
    let z = q.dot(f);
    if z <= 0.0 {
        return None;
    }
    let (s, t) = (q.dot(r) / z, q.dot(u) / z);
    let res = resolution as f64;
    Some(((s + 1.0) * 0.5 * res, (1.0 - t) * 0.5 * res, z))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn faces_are_right_handed_and_cover_the_sphere() {
        for face in Face::ALL {
            let (f, u, r) = face.frame();
            assert_eq!(r, f.cross(u));
            assert_eq!(f.dot(u), 0.0);
        }
        let dirs: Vec<DVec3> = Face::ALL.iter().map(|f| f.frame().0).collect();
        for a in [
            DVec3::X,
            DVec3::NEG_X,
            DVec3::Y,
            DVec3::NEG_Y,
            DVec3::Z,
            DVec3::NEG_Z,
        ] {
            assert_eq!(dirs.iter().filter(|d| **d == a).count(), 1);
        }
    }

    #[test]
    fn shared_edge_corners_are_bit_identical_across_faces() {
        let res = 37; // not a power of two on purpose
        let mut points = std::collections::HashMap::<[u64; 3], usize>::new();
        for face in Face::ALL {
            for k in 0..=res {
                for (i, j) in [(0, k), (res, k), (k, 0), (k, res)] {
                    let p = corner_cube_point(face, i, j, res).normalize();
                    *points.entry(p.to_array().map(f64::to_bits)).or_default() += 1;
                }
            }
        }
        // Every border corner is on 2 faces (3 for the 8 cube corners), seen twice per
        // face at the face's own corners.
        let (mut twice, mut cube_corners) = (0, 0);
        for n in points.values() {
            match n {
                2 => twice += 1,
                6 => cube_corners += 1,
                other => panic!("a border point is shared by {other} face-edges"),
            }
        }
        assert_eq!(cube_corners, 8);
        assert_eq!(twice, 12 * (res as usize - 1));
    }

    #[test]
    fn faces_serialise_as_their_short_names() {
        for face in Face::ALL {
            let json = serde_json::to_string(&face).unwrap();
            assert_eq!(json, format!("\"{}\"", face.name()));
            assert_eq!(serde_json::from_str::<Face>(&json).unwrap(), face);
        }
        assert!(serde_json::from_str::<Face>("\"up\"").is_err());
    }

    #[test]
    fn projection_inverts_the_corner_grid() {
        let res = 64;
        for face in Face::ALL {
            for (i, j) in [(0, 0), (3, 60), (64, 17), (32, 32)] {
                let q = corner_cube_point(face, i, j, res) * 7.5;
                let (x, y, z) = project(face, q, res).unwrap();
                assert!(
                    (x - i as f64).abs() < 1e-9
                        && (y - j as f64).abs() < 1e-9
                        && (z - 7.5).abs() < 1e-12
                );
            }
        }
    }
}
