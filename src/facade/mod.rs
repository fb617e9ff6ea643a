//! The Facade (Disney, Big Hero 6): a static set seen from one point, baked into six
//! faces of radiance and depth, each turned into a mesh pushed out to the captured depth
//! that emits the captured radiance back into the scene.
//!
//! This layer makes Facades and sits above the renderer, which it drives: `capture` (the
//! face cameras, tiles, assembling a face), `mesh` (uniform and adaptive meshing, depth
//! error), `bake` (all of it for one capture point, for `facade bake`; the orchestrator
//! runs the same steps as separate tasks). What a Facade *is* (its data and files) is
//! `crate::asset`; its geometry is `crate::cubemap`; its settings are `crate::settings`.

pub mod bake;
pub mod capture;
pub mod mesh;

use crate::asset::AssetError;
use crate::cubemap::Face;
use crate::error::Culprit;
use crate::render::{Rect, RenderError};
use crate::settings::SettingError;

/// Why capturing, meshing or baking a Facade failed.
#[derive(Debug, thiserror::Error)]
pub enum FacadeError {
    /// A setting is not allowed (resolution, tiles, mesh, sky distance, ...).
    #[error(transparent)]
    Setting(#[from] SettingError),
    #[error(transparent)]
    Render(#[from] RenderError),
    #[error(transparent)]
    Asset(#[from] AssetError),
    #[error("tile ({tx}, {ty}) is outside the {tiles}x{tiles} tiles of a face")]
    NoSuchTile { tx: u32, ty: u32, tiles: u32 },
    #[error("a tile of face {tile} was given to face {face}")]
    WrongFace { tile: Face, face: Face },
    #[error("tile {rect:?} is outside a {resolution}x{resolution} face")]
    TileOutsideFace { rect: Rect, resolution: u32 },
    #[error("tiles of face {face} overlap at pixel ({x}, {y})")]
    TilesOverlap { face: Face, x: usize, y: usize },
    #[error("no tile covers pixel ({x}, {y}) of face {face}")]
    Uncovered { face: Face, x: usize, y: usize },
}

impl FacadeError {
    pub(crate) fn culprit(&self) -> Culprit {
        match self {
            FacadeError::Setting(_) => Culprit::Input,
            FacadeError::Render(e) => e.culprit(),
            FacadeError::Asset(e) => e.culprit(),
            // Tiles that don't make up a face are the caller's mistake, not the user's.
            FacadeError::NoSuchTile { .. }
            | FacadeError::WrongFace { .. }
            | FacadeError::TileOutsideFace { .. }
            | FacadeError::TilesOverlap { .. }
            | FacadeError::Uncovered { .. } => Culprit::Machine,
        }
    }
}
