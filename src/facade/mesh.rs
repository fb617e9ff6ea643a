//! Meshing a captured face: a grid on the face, each vertex pushed along its own view ray
//! to the captured depth.
//!
//! - Vertices sit on pixel corners; a vertex's depth is the depth captured along that
//!   corner's own ray (`capture::Rig::corner_depths`), so a vertex lies on the surface it
//!   stands for, and neighbouring faces, whose shared corners cast identical rays, meet
//!   exactly. Sky (+inf) goes to `sky_distance`, keeping its radiance; depths are clamped
//!   below at `MIN_DEPTH_FRACTION * sky_distance` so a capture point touching a surface
//!   still gives a valid mesh.
//! - UVs are each vertex's place in its face image (x / R, y / R, v down): the radiance is
//!   projected, not baked per vertex.
//! - `uniform:G` is the production method: G x G cells of R / G pixels.
//! - `adaptive:TOL` refines a quadtree only where the mesh misses the captured depth by
//!   more than TOL (relative: |z_mesh - z| / z). A planar triangle's 1/z is linear in image
//!   space, so the miss at a corner is exact. Leaves of different sizes meet without
//!   T-junction cracks: every leaf is triangulated as a fan over all vertices on its edges.
//!   Every pixel corner on the face border is a vertex, so the two faces of an edge, whose
//!   quadtrees differ inside, still share exactly the same border vertices and edges.
//!   (Refining the border in 1D from its own depths would also be shared, but the
//!   quadtree's corners on the border would then have to be a subset of it, which the
//!   interior refinement can't promise.)
//! - Discontinuities: a triangle seen nearly edge-on (its normal more than
//!   `GRAZING_DEGREES` from its view ray) spans a depth jump. `keep` leaves it (a
//!   stretched rubber sheet), `cut` removes it (a hole).

use super::FacadeError;
use crate::asset::{FaceCapture, FaceMesh, FaceSummary};
use crate::cubemap::corner_cube_point;
use crate::settings::{Discontinuity, MeshMode, MeshSettings, check_sky_distance};
use glam::DVec3;

pub(crate) const GRAZING_DEGREES: f64 = 85.0;
pub(crate) const MIN_DEPTH_FRACTION: f64 = 1e-9;

/// The depth a vertex at corner (i, j) is displaced to.
#[inline]
fn vertex_depth(c: &FaceCapture, i: u32, j: u32, sky: f64) -> f64 {
    let z = c.corner(i, j) as f64;
    if z.is_finite() {
        z.max(MIN_DEPTH_FRACTION * sky)
    } else {
        sky
    }
}

/// Relative depth miss of the plane through three corners, at corner (i, j) in their
/// triangle (image-space barycentrics; 1/z is linear there).
struct DepthGrid<'a> {
    capture: &'a FaceCapture,
    sky: f64,
}

impl DepthGrid<'_> {
    fn z(&self, i: u32, j: u32) -> f64 {
        vertex_depth(self.capture, i, j, self.sky)
    }

    /// Max relative miss over the grid points of quad (x0, y0, size) if it is split along
    /// its (x0, y0)-(x1, y1) diagonal.
    fn quad_error(&self, x0: u32, y0: u32, size: u32) -> f64 {
        let (x1, y1) = (x0 + size, y0 + size);
        let inv = |i, j| 1.0 / self.z(i, j);
        let (a, b, c, d) = (inv(x0, y0), inv(x1, y0), inv(x1, y1), inv(x0, y1));
        let mut worst = 0f64;
        for j in y0..=y1 {
            for i in x0..=x1 {
                let (u, v) = ((i - x0) as f64 / size as f64, (j - y0) as f64 / size as f64);
                // Upper-right triangle (a, b, c) where u >= v, lower-left (a, c, d) otherwise.
                let pred = if u >= v {
                    a + (b - a) * u + (c - b) * v
                } else {
                    a + (c - d) * u + (d - a) * v
                };
                let z = self.z(i, j);
                worst = worst.max((1.0 / pred - z).abs() / z);
            }
        }
        worst
    }
}

/// What meshing a face found, beside the mesh itself.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct MeshStats {
    /// Triangles that span a depth discontinuity (removed if the mode is `cut`).
    pub discontinuities: usize,
}

/// Meshes one captured face; sky corners go to `sky_distance` (see [`super::bake::sky_distance`]).
pub fn mesh_face(
    capture: &FaceCapture,
    settings: &MeshSettings,
    sky_distance: f64,
) -> Result<(FaceMesh, MeshStats), FacadeError> {
    let res = capture.resolution;
    settings.check(res)?;
    let grid = DepthGrid {
        capture,
        sky: check_sky_distance(sky_distance)?,
    };
    let n = (res + 1) as usize;
    let mut marked = vec![false; n * n];
    let mark = |marked: &mut Vec<bool>, i: u32, j: u32| marked[j as usize * n + i as usize] = true;
    let mut leaves: Vec<(u32, u32, u32)> = Vec::new();
    match settings.mode {
        MeshMode::Uniform { grid: g } => {
            let size = res / g;
            for y in 0..g {
                for x in 0..g {
                    leaves.push((x * size, y * size, size));
                }
            }
        }
        MeshMode::Adaptive { tolerance } => {
            let mut stack = vec![(0, 0, res)];
            while let Some((x, y, s)) = stack.pop() {
                if s > 1 && grid.quad_error(x, y, s) > tolerance {
                    let h = s / 2;
                    stack.extend_from_slice(&[
                        (x, y, h),
                        (x + h, y, h),
                        (x, y + h, h),
                        (x + h, y + h, h),
                    ]);
                } else {
                    leaves.push((x, y, s));
                }
            }
            leaves.sort_unstable();
            // Every border corner is a vertex: the face next door has the same ones (its
            // corners cast the same rays), whatever either quadtree chose inside.
            for k in 0..=res {
                for (i, j) in [(k, 0), (k, res), (0, k), (res, k)] {
                    mark(&mut marked, i, j);
                }
            }
        }
    }
    for &(x, y, s) in &leaves {
        for (i, j) in [(x, y), (x + s, y), (x + s, y + s), (x, y + s)] {
            mark(&mut marked, i, j);
        }
    }

    // Orientation: on the undisplaced cube face, is image-clockwise the front side?
    let (forward, _, _) = capture.face.frame();
    let q = |i, j| corner_cube_point(capture.face, i, j, res);
    let flip = (q(1, 0) - q(0, 0)).cross(q(1, 1) - q(0, 0)).dot(forward) > 0.0;

    let mut index = vec![u32::MAX; n * n];
    let mut mesh = FaceMesh {
        face: capture.face,
        positions: Vec::new(),
        uvs: Vec::new(),
        triangles: Vec::new(),
    };
    let mut stats = MeshStats::default();
    let mut world = Vec::new();
    let mut vertex = |mesh: &mut FaceMesh, world: &mut Vec<DVec3>, i: u32, j: u32| -> u32 {
        let k = j as usize * n + i as usize;
        if index[k] == u32::MAX {
            let p = q(i, j) * grid.z(i, j);
            index[k] = mesh.positions.len() as u32;
            mesh.positions.push(p.as_vec3());
            world.push(p);
            mesh.uvs
                .push([i as f32 / res as f32, j as f32 / res as f32]);
        }
        index[k]
    };
    let cos_grazing = GRAZING_DEGREES.to_radians().cos();
    let mut emit = |mesh: &mut FaceMesh, world: &[DVec3], t: [u32; 3]| {
        let t = if flip { [t[0], t[2], t[1]] } else { t };
        let [a, b, c] = t.map(|v| world[v as usize]);
        let nrm = (b - a).cross(c - a);
        let centroid = (a + b + c) / 3.0;
        let edge_on =
            nrm.length() == 0.0 || (nrm.normalize().dot(centroid.normalize())).abs() < cos_grazing;
        if edge_on {
            stats.discontinuities += 1;
            if settings.discontinuity == Discontinuity::Cut {
                return;
            }
        }
        mesh.triangles.push(t);
    };
    for &(x, y, s) in &leaves {
        // Perimeter vertices in order: top edge left to right, right edge down, bottom
        // edge right to left, left edge up.
        let mut ring: Vec<(u32, u32)> = Vec::with_capacity(8);
        let is = |i: u32, j: u32| marked[j as usize * n + i as usize];
        for i in x..x + s {
            if is(i, y) {
                ring.push((i, y));
            }
        }
        for j in y..y + s {
            if is(x + s, j) {
                ring.push((x + s, j));
            }
        }
        for i in (x + 1..=x + s).rev() {
            if is(i, y + s) {
                ring.push((i, y + s));
            }
        }
        for j in (y + 1..=y + s).rev() {
            if is(x, j) {
                ring.push((x, j));
            }
        }
        let ids: Vec<u32> = ring
            .iter()
            .map(|&(i, j)| vertex(&mut mesh, &mut world, i, j))
            .collect();
        if ids.len() == 4 {
            emit(&mut mesh, &world, [ids[0], ids[1], ids[2]]);
            emit(&mut mesh, &world, [ids[0], ids[2], ids[3]]);
        } else {
            let centre = vertex(&mut mesh, &mut world, x + s / 2, y + s / 2);
            for k in 0..ids.len() {
                emit(
                    &mut mesh,
                    &world,
                    [centre, ids[k], ids[(k + 1) % ids.len()]],
                );
            }
        }
    }
    Ok((mesh, stats))
}

/// How well a mesh follows the captured depth, measured at every pixel corner it covers.
#[derive(Debug, Clone, Copy, Default, serde::Serialize, serde::Deserialize)]
pub struct MeshError {
    /// Largest |z_mesh - z| / z.
    pub max_relative: f64,
    pub mean_relative: f64,
    /// Fraction of pixel corners no triangle covers (holes cut at discontinuities).
    pub uncovered: f64,
}

/// The manifest's line for one face: its mesh, what meshing found, how well it fits.
pub(crate) fn face_summary(mesh: &FaceMesh, stats: MeshStats, error: MeshError) -> FaceSummary {
    FaceSummary {
        face: mesh.face,
        vertices: mesh.positions.len(),
        triangles: mesh.triangles.len(),
        discontinuities: stats.discontinuities,
        max_depth_error: error.max_relative,
        mean_depth_error: error.mean_relative,
        uncovered: error.uncovered,
    }
}

pub fn depth_error(mesh: &FaceMesh, capture: &FaceCapture, sky_distance: f64) -> MeshError {
    let res = capture.resolution;
    let n = (res + 1) as usize;
    let grid = DepthGrid {
        capture,
        sky: sky_distance,
    };
    let mut best = vec![f64::INFINITY; n * n];
    for t in &mesh.triangles {
        let p = t.map(|v| {
            let [u, w] = mesh.uvs[v as usize];
            (
                (u * res as f32).round() as i64,
                (w * res as f32).round() as i64,
            )
        });
        let inv = t.map(|v| {
            let [u, w] = mesh.uvs[v as usize];
            1.0 / grid.z(
                (u * res as f32).round() as u32,
                (w * res as f32).round() as u32,
            )
        });
        let (x0, x1) = (
            p.iter().map(|q| q.0).min().unwrap(),
            p.iter().map(|q| q.0).max().unwrap(),
        );
        let (y0, y1) = (
            p.iter().map(|q| q.1).min().unwrap(),
            p.iter().map(|q| q.1).max().unwrap(),
        );
        let area =
            ((p[1].0 - p[0].0) * (p[2].1 - p[0].1) - (p[2].0 - p[0].0) * (p[1].1 - p[0].1)) as f64;
        if area == 0.0 {
            continue;
        }
        for j in y0..=y1 {
            for i in x0..=x1 {
                let edge = |a: (i64, i64), b: (i64, i64)| {
                    ((b.0 - a.0) * (j - a.1) - (i - a.0) * (b.1 - a.1)) as f64 / area
                };
                let (w0, w1, w2) = (edge(p[1], p[2]), edge(p[2], p[0]), edge(p[0], p[1]));
                if w0 < 0.0 || w1 < 0.0 || w2 < 0.0 {
                    continue;
                }
                let pred = w0 * inv[0] + w1 * inv[1] + w2 * inv[2];
                let z = grid.z(i as u32, j as u32);
                let e = (1.0 / pred - z).abs() / z;
                let k = j as usize * n + i as usize;
                best[k] = best[k].min(e);
            }
        }
    }
    let covered: Vec<f64> = best.iter().copied().filter(|e| e.is_finite()).collect();
    MeshError {
        max_relative: covered.iter().copied().fold(0.0, f64::max),
        mean_relative: covered.iter().sum::<f64>() / covered.len().max(1) as f64,
        uncovered: 1.0 - covered.len() as f64 / best.len() as f64,
    }
}
