//! The Facade (Disney, Big Hero 6): a static set seen from one point, baked into six
//! faces of radiance and depth, each turned into a mesh pushed out to the captured depth
//! that emits the captured radiance back into the scene.
//!
//! `capture` (the face cameras, tiles and faces), `mesh`
//! (uniform and adaptive meshing), `asset` (the directory that is a Facade), `bake`
//! (all of it for one capture point).

pub mod bake;
pub mod capture;
pub mod mesh;
