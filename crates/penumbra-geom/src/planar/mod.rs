//! The planar classes' geometry (VE, EV, EVn): the wedge of an event, its
//! exact cut with a triangle, and the 2D visibility sweep inside the wedge.

pub mod visibility;
pub mod wedge_triangle;
