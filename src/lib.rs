//! # penumbra
//!
//! Discontinuity meshing: given a triangle scene and an area light, find every
//! surface across which the visible part of the light changes, propagate it
//! through the scene with an acceleration structure, and output the shadow
//! boundary curves on the receiving faces; then insert them into a mesh of
//! every face, light its vertices with the exactly visible part of the light,
//! and write or render it.
//!
//! This facade re-exports the workspace crates:
//! [`geom`] (primitives and exact predicates), [`scene`] (loading, light,
//! adjacency, silhouettes), [`events`] (event enumeration), [`accel`] (the
//! accelerator trait and brute force), the structures [`voxel`], [`octree`],
//! [`kdop`], [`obb`], [`bsp`] (with the [`structures`] registry), [`propagate`] (the driver) and
//! [`mesh`] (the discontinuity mesh, its lighting, files and pictures).

pub mod structures;

pub use penumbra_accel as accel;
pub use penumbra_bsp as bsp;
pub use penumbra_events as events;
pub use penumbra_geom as geom;
pub use penumbra_kdop as kdop;
pub use penumbra_mesh as mesh;
pub use penumbra_obb as obb;
pub use penumbra_octree as octree;
pub use penumbra_propagate as propagate;
pub use penumbra_scene as scene;
pub use penumbra_voxel as voxel;

#[doc = include_str!("../README.md")]
#[cfg(doctest)]
pub struct ReadmeDoctests;
