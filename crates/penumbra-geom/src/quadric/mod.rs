//! The quadric classes' geometry: EEE ruled quadrics (a light edge and two
//! scene edges) and EEEn quadrics (three scene edges through a polygon
//! light) — exact valid parameter sets, planar degenerate fans, face hits
//! and rational conic arcs — and the convex volumes that select and cull the
//! faces their lines can reach ([`volumes`]). `eeen` builds on `eee`, never
//! the other way.

pub mod contact;
pub mod eee;
pub mod eeen;
pub mod volumes;
