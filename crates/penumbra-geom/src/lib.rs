//! # penumbra-geom
//!
//! The f64 geometric primitives of penumbra and the exact predicates every
//! decision goes through, in three layers:
//! * [`kernel`] — orientation predicates in a fast filtered and an exact mode
//!   ([`predicates`]), exactly represented points and linear forms
//!   ([`exact`]);
//! * [`planar`] — planar discontinuity wedges and their exact intersection
//!   with triangles ([`wedge_triangle`]), 2D visibility inside a wedge
//!   ([`visibility`]);
//! * [`quadric`] — EEE ruled quadrics with their exact parameter sets and
//!   rational arcs ([`eee`]), EEEn quadrics (three scene edges through a
//!   polygon light, [`eeen`]);
//!
//! and planes with three-way classification ([`plane`]). The modules are
//! also reachable at the crate root (`penumbra_geom::predicates`, …).
//!
//! Depends on `glam` (vectors) and `robust` (adaptive exact `orient3d`) only;
//! it must not depend on any other penumbra crate — everything else builds on it.
//!
//! # Conventions
//! * One scalar: [`Real`] = `f64`; points are `glam::DVec3`.
//! * `orient3d(a, b, c, d) > 0` when `d` is in front of the counter-clockwise
//!   triangle `a, b, c` (on the side its normal `(b − a) × (c − a)` points to).
//! * A [`Plane`] `{n, d}` is `n · x = d`; *below* is `n · x < d`.

pub mod kernel;
pub mod planar;
pub mod plane;
pub mod quadric;

pub use kernel::{exact, predicates};
pub use planar::{visibility, wedge_triangle};
pub use quadric::{contact, eee, eeen};

/// Helpers for this workspace's tests (deterministic random numbers and the
/// property tests' case counts), shared by every crate's tests; not part of
/// the library's API.
#[doc(hidden)]
pub mod testing {
    /// Deterministic uniform doubles in `[−1, 1)` (xorshift64).
    pub fn uniform(seed: u64) -> impl FnMut() -> f64 {
        let mut state = seed;
        move || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
        }
    }

    /// `n` property-test cases, times `PENUMBRA_TEST_SCALE` in the long run
    /// (`cargo xtask long`).
    pub fn cases(n: u32) -> u32 {
        let k = std::env::var("PENUMBRA_TEST_SCALE").map_or(1, |s| s.parse().expect("PENUMBRA_TEST_SCALE"));
        n.saturating_mul(k).max(1)
    }
}

#[cfg(test)]
pub(crate) use testing::{cases as test_cases, uniform as test_uniform};

/// The one scalar type of the project.
pub type Real = f64;

pub use eee::{EeeInput, EeeInterval, EeeReject, EeeSurface, FacePlane, Hit, Quadric, RationalArc, TriangleEdges};
pub use eeen::{EeenDecision, EeenFan, EeenInput, EeenInterval, EeenReject, EeenSurface};
pub use exact::{Constraint, Lin, Pt};
pub use plane::{Plane, Side};
pub use predicates::{Expansion, Field, Interval, Mode, Predicates, PreparedPlane, Rational, Sign};
pub use visibility::{Piece, Span, Visibility};
pub use wedge_triangle::{PendingFar, PlanarWedge, TriangleCut, WedgeError, WedgeKind};
