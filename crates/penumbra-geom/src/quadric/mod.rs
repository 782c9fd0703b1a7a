//! The quadric classes' geometry: EEE ruled quadrics (a light edge and two
//! scene edges) and EEEn quadrics (three scene edges through a polygon
//! light) — exact valid parameter sets, planar degenerate fans, face hits
//! and rational conic arcs.

pub mod eee;
pub mod eeen;
