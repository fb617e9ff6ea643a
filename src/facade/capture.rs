//! Capturing a set from a point: each face is split into T x T tiles (the unit of work a
//! farm schedules); a tile holds the face's radiance, alpha and axis depth for its pixels
//! and the depth at its pixel corners (what meshing displaces vertices to). Assembling the
//! tiles of a face gives exactly the bytes of capturing the face whole.

use super::FacadeError;
use crate::asset::FaceCapture;
use crate::cubemap::{Face, corner_cube_point};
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
        settings.check()?;
        let camera = camera(
            Face::PX,
            settings.at,
            settings.resolution,
            0.0,
            f64::INFINITY,
        );
        Ok(Rig {
            prepared: Prepared::at(set, camera),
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

    /// Depth along each corner's own ray (see `cubemap` for why these rays agree across faces).
    fn corner_depths(&self, face: Face, rect: Rect) -> Vec<f32> {
        let g = &self.prepared.geometry;
        let res = self.settings.resolution;
        let mut out = Vec::with_capacity(((rect.width + 1) * (rect.height + 1)) as usize);
        for j in rect.y..=rect.y + rect.height {
            for i in rect.x..=rect.x + rect.width {
                let p = corner_cube_point(face, i, j, res);
                let len = p.length();
                let dir = Vec3A::from((p / len).as_vec3());
                let z = match g.intersect(Vec3A::ZERO, dir, 0.0, f32::INFINITY) {
                    // Local t -> world distance -> axis depth (the cube point has axis length 1).
                    Some(hit) => (hit.t as f64 / g.scale / len) as f32,
                    None => f32::INFINITY,
                };
                out.push(z);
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
