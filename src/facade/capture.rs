//! Capturing a set from a point: each face is split into T x T tiles (the unit of work a
//! farm schedules); a tile holds the face's radiance, alpha and axis depth for its pixels
//! and the depth at its pixel corners (what meshing displaces vertices to). Assembling the
//! tiles of a face gives exactly the bytes of capturing the face whole.

use super::FacadeError;
use crate::asset::FaceCapture;
use crate::cubemap::{Face, corner_cube_point};
use crate::render::geometry::Geometry;
use crate::render::{self, Prepared, Rect, RenderSettings, RenderStats};
use crate::scene::{Camera, FovAxis, Scene};
use crate::settings::CaptureSettings;
use glam::{DVec3, Vec3A};

type Result<T, E = FacadeError> = std::result::Result<T, E>;

/// The pixel rectangle of tile (tx, ty): the face split as evenly as possible.
pub(crate) fn tile_rect(s: &CaptureSettings, tx: u32, ty: u32) -> Rect {
    let edge = |k: u32| (k as u64 * s.resolution as u64 / s.tiles as u64) as u32;
    Rect {
        x: edge(tx),
        y: edge(ty),
        width: edge(tx + 1) - edge(tx),
        height: edge(ty + 1) - edge(ty),
    }
}

/// The renderer camera of `face` at `at`: 90 degrees, square, `resolution` pixels a side,
/// oriented as the cube map's table says (`cubemap`).
pub(crate) fn camera(face: Face, at: DVec3, resolution: u32, near: f64, far: f64) -> Camera {
    let (forward, up, right) = face.frame();
    Camera {
        name: format!("facade-{}", face.name()),
        position: at,
        left: -right,
        up,
        forward,
        fov_degrees: 90.0,
        fov_axis: FovAxis::X,
        width: resolution,
        height: resolution,
        near,
        far,
    }
}

/// One captured tile of one face.
pub(crate) struct FaceTile {
    pub face: Face,
    pub rect: Rect,
    pub rgba: Vec<[f32; 4]>,
    /// Axis depth through each pixel centre (+inf: sky).
    pub z: Vec<f32>,
    /// Axis depth at each pixel corner of the tile, (w + 1) x (h + 1), row-major.
    pub corners: Vec<f32>,
}

/// The static set prepared once for every face and tile of a capture point.
pub struct Rig<'s> {
    prepared: Prepared<'s>,
    settings: CaptureSettings,
}

impl<'s> Rig<'s> {
    /// Checks `settings` and builds the set's BVH once for every tile and face.
    pub fn new(set: &'s Scene, settings: CaptureSettings) -> Result<Self> {
        Self::with_geometry(set, settings, |set, at| {
            std::sync::Arc::new(Geometry::build(set, at))
        })
    }

    /// `new`, with the set's geometry from `geometry(set, settings.at)`, which must give
    /// `Geometry::build(set, settings.at)` (or a copy of it built before).
    pub(crate) fn with_geometry(
        set: &'s Scene,
        settings: CaptureSettings,
        geometry: impl FnOnce(&Scene, DVec3) -> std::sync::Arc<Geometry>,
    ) -> Result<Self> {
        settings.check()?;
        let camera = camera(
            Face::PX,
            settings.at,
            settings.resolution,
            0.0,
            f64::INFINITY,
        );
        Ok(Rig {
            prepared: Prepared::with_geometry(set, camera, geometry(set, settings.at)),
            settings,
        })
    }

    /// Renders tile (tx, ty) of `face`: the tile, and what rendering it did and cost.
    pub(crate) fn capture_tile(
        &mut self,
        face: Face,
        tx: u32,
        ty: u32,
        threads: usize,
    ) -> Result<(FaceTile, RenderStats)> {
        let s = &self.settings;
        if tx >= s.tiles || ty >= s.tiles {
            return Err(FacadeError::NoSuchTile {
                tx,
                ty,
                tiles: s.tiles,
            });
        }
        let rect = tile_rect(s, tx, ty);
        self.prepared.camera = camera(face, s.at, s.resolution, 0.0, f64::INFINITY);
        let settings = RenderSettings {
            camera: None,
            spp: s.spp,
            seed: s.seed,
            max_depth: s.max_depth,
            tile: Some(rect),
            threads,
            aovs: Default::default(),
        };
        let (image, stats) = render::render(&self.prepared, &settings)?;
        let corners = self.corner_depths(face, rect);
        let tile = FaceTile {
            face,
            rect,
            rgba: image.rgba,
            z: image.z,
            corners,
        };
        Ok((tile, stats))
    }

    /// Depth along each corner's own ray (see `cubemap` for why these rays agree across
    /// faces), made robust to the cracks between triangles (`corner_depth`).
    fn corner_depths(&self, face: Face, rect: Rect) -> Vec<f32> {
        let g = &self.prepared.geometry;
        let res = self.settings.resolution;
        let mut out = Vec::with_capacity(((rect.width + 1) * (rect.height + 1)) as usize);
        for j in rect.y..=rect.y + rect.height {
            for i in rect.x..=rect.x + rect.width {
                out.push(corner_depth(g, corner_cube_point(face, i, j, res)));
            }
        }
        out
    }

    /// Captures a whole face tile by tile, and assembles it.
    pub fn capture_face(
        &mut self,
        face: Face,
        threads: usize,
    ) -> Result<(FaceCapture, Vec<RenderStats>)> {
        let t = self.settings.tiles;
        let mut tiles = Vec::with_capacity((t * t) as usize);
        let mut stats = Vec::with_capacity((t * t) as usize);
        for ty in 0..t {
            for tx in 0..t {
                let (tile, s) = self.capture_tile(face, tx, ty, threads)?;
                tiles.push(tile);
                stats.push(s);
            }
        }
        Ok((assemble(face, self.settings.resolution, &tiles)?, stats))
    }
}

/// How far (radians, about) a corner's helper rays lean off the corner's own ray: far
/// above the f32 rounding of a hit's barycentrics (a relative 1e-7) so they land clear of
/// any edge the corner ray runs along, far below a pixel (2 / R rad: 5e-4 at R = 4096).
const LEAN: f64 = 1.0 / 65536.0;
/// A helper ray's hit replaces the corner ray's when nearer by more than this (relative).
/// On a smooth surface the helpers' depths differ from the corner's by about LEAN (times
/// the slope), far below it; through a crack or past a silhouette they differ by a lot.
const CRACK: f64 = 1e-3;
/// Rays traced per pixel corner: its own and one leaning toward each octant (+-1, +-1, +-1).
pub(crate) const RAYS_PER_CORNER: u64 = 9;

/// The axis depth of a pixel corner whose cube point is `p`.
///
/// A corner ray that runs exactly along an edge of the set (a cube-face border along a
/// room's wall-to-wall edge, a quad's diagonal) meets two triangles exactly at their
/// shared edge, where one-ulp rounding decides what it reports. Before the renderer's
/// triangle test was watertight it could report neither, and the ray leaked to the sky or
/// to whatever is behind: at the scales where the set's coordinates are powers of two the
/// ties happened to resolve as hits, at any other scale they didn't (the Cornell box at
/// scale 3 lost 37 of its +X face's corners to the sky against 16 at scale 1, and gained
/// 1,600 triangles). Watertight, it still differs by scale without the leaning rays below
/// (7,738 triangles at scale 3 against 7,468 at scale 1; not traced further, likely rays
/// that graze a wall's plane). So a corner also traces
/// eight rays leaning by `LEAN` toward the eight octants, of which some land inside the
/// triangles met at the edge (at a room's corner, where three walls meet, only a lean off
/// all three axes does: hence octants, not axes), and, if the nearest of them is nearer
/// than its own hit by more than `CRACK`, takes where its own ray meets that triangle's
/// plane (the edge itself); otherwise its own ray's depth, exactly. The leans are in
/// world axes, not the face's own, so the two faces of an edge still trace the same rays
/// for its corners and agree.
fn corner_depth(g: &Geometry, p: DVec3) -> f32 {
    let len = p.length();
    let d = p / len;
    let trace =
        |dir: DVec3| g.intersect(Vec3A::ZERO, Vec3A::from(dir.as_vec3()), 0.0, f32::INFINITY);
    // Local distances along rays from the capture point (the local frame's origin).
    let own = trace(d).map_or(f64::INFINITY, |hit| hit.t as f64);
    let nearest = (0..8)
        .filter_map(|k| {
            let sign = |bit: u32| if k & bit == 0 { 1.0 } else { -1.0 };
            let lean = DVec3::new(sign(1), sign(2), sign(4)) * LEAN;
            let hit = trace((d + lean).normalize())?;
            // Where the corner's own ray meets the plane of the triangle the lean hit: on
            // that surface exactly (the lean's own distance is off by LEAN times the
            // slope), unless the plane is nearly along the ray.
            let n = hit.normal.as_dvec3();
            let on_plane = n.dot(hit.p.as_dvec3()) / n.dot(d);
            let t = hit.t as f64;
            Some(if (on_plane - t).abs() <= CRACK * t {
                on_plane
            } else {
                t
            })
        })
        .fold(f64::INFINITY, f64::min);
    let t = if nearest < own * (1.0 - CRACK) {
        nearest
    } else {
        own
    };
    // Local distance -> world distance -> axis depth (the cube point has axis length 1).
    (t / g.scale / len) as f32
}

/// Puts tiles together into a face. Every pixel must be covered exactly once; corners
/// shared by neighbouring tiles are identical and taken from either.
pub(crate) fn assemble(face: Face, resolution: u32, tiles: &[FaceTile]) -> Result<FaceCapture> {
    let r = resolution as usize;
    let mut rgba = vec![[0f32; 4]; r * r];
    let mut z = vec![0f32; r * r];
    let mut corners = vec![0f32; (r + 1) * (r + 1)];
    let mut covered = vec![false; r * r];
    for t in tiles {
        if t.face != face {
            return Err(FacadeError::WrongFace { tile: t.face, face });
        }
        let Rect {
            x,
            y,
            width,
            height,
        } = t.rect;
        let (x, y, w, h) = (x as usize, y as usize, width as usize, height as usize);
        if x + w > r || y + h > r {
            return Err(FacadeError::TileOutsideFace {
                rect: t.rect,
                resolution,
            });
        }
        for row in 0..h {
            for col in 0..w {
                let (dst, src) = ((y + row) * r + x + col, row * w + col);
                if covered[dst] {
                    return Err(FacadeError::TilesOverlap {
                        face,
                        x: x + col,
                        y: y + row,
                    });
                }
                covered[dst] = true;
                rgba[dst] = t.rgba[src];
                z[dst] = t.z[src];
            }
        }
        for row in 0..=h {
            for col in 0..=w {
                corners[(y + row) * (r + 1) + x + col] = t.corners[row * (w + 1) + col];
            }
        }
    }
    if let Some(i) = covered.iter().position(|c| !c) {
        return Err(FacadeError::Uncovered {
            face,
            x: i % r,
            y: i / r,
        });
    }
    Ok(FaceCapture {
        face,
        resolution,
        rgba,
        z,
        corners,
    })
}
