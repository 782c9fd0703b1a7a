//! parry3d as the independent oracle for box-vs-plane classification: our
//! AABB and OBB projections (and so Below / Straddles / Above) equal the ones
//! from parry's `project_on_axis` and support points.

use glam::{DMat3, DQuat, DVec3};
use parry3d_f64::bounding_volume::Aabb as PAabb;
use parry3d_f64::math::Pose;
use parry3d_f64::shape::{Cuboid, SupportMap};
use penumbra_accel::util::Aabb;
use penumbra_geom::{Plane, Side};
use penumbra_obb::Obb;
use proptest::prelude::*;

fn unit() -> impl Strategy<Value = DVec3> {
    (-1.0f64..1.0, -1.0f64..1.0, -1.0f64..1.0)
        .prop_filter("non-zero", |(x, y, z)| x * x + y * y + z * z > 1e-6)
        .prop_map(|(x, y, z)| DVec3::new(x, y, z).normalize())
}
fn point() -> impl Strategy<Value = DVec3> {
    (-10.0f64..10.0, -10.0f64..10.0, -10.0f64..10.0).prop_map(|(x, y, z)| DVec3::new(x, y, z))
}
fn classify((lo, hi): (f64, f64), d: f64) -> Side {
    Plane { n: DVec3::X, d }.classify_interval(lo, hi, 0.0)
}

proptest! {
    #![proptest_config(ProptestConfig { cases: penumbra_geom::testing::cases(2000), ..ProptestConfig::default() })]

    #[test]
    fn aabb_projection_matches_parry(a in point(), b in point(), n in unit(), t in -1.5f64..1.5) {
        let (lo, hi) = (a.min(b), a.max(b));
        let ours = Aabb { lo, hi }.project(n);
        let theirs = PAabb::new(lo, hi).project_on_axis(n);
        let tol = 1e-12 * (1.0 + lo.abs().max(hi.abs()).max_element());
        prop_assert!((ours.0 - theirs.0).abs() <= tol && (ours.1 - theirs.1).abs() <= tol, "{ours:?} {theirs:?}");
        // A plane through a point of the projection range (or beyond it), away from ties.
        let d = ours.0 + (ours.1 - ours.0) * (0.5 + t);
        prop_assume!((d - ours.0).abs() > tol * 10.0 && (d - ours.1).abs() > tol * 10.0);
        prop_assert_eq!(classify(ours, d), classify(theirs, d));
    }

    #[test]
    fn obb_projection_matches_parry(c in point(), axis in unit(), angle in -3.0f64..3.0, h in (0.01f64..5.0, 0.01f64..5.0, 0.01f64..5.0), n in unit(), t in -1.5f64..1.5) {
        let rot = DQuat::from_axis_angle(axis, angle);
        let m = DMat3::from_quat(rot);
        let half = DVec3::new(h.0, h.1, h.2);
        let obb = Obb { center: c, axes: [m.x_axis, m.y_axis, m.z_axis], half };
        let ours = obb.project(n);
        let pose = Pose::from_parts(c, rot);
        let cub = Cuboid::new(half);
        let theirs = (-cub.support_point(&pose, -n).dot(-n), cub.support_point(&pose, n).dot(n));
        let tol = 1e-9 * (1.0 + c.abs().max_element() + half.max_element());
        prop_assert!((ours.0 - theirs.0).abs() <= tol && (ours.1 - theirs.1).abs() <= tol, "{ours:?} {theirs:?}");
        let d = ours.0 + (ours.1 - ours.0) * (0.5 + t);
        prop_assume!((d - ours.0).abs() > tol * 10.0 && (d - ours.1).abs() > tol * 10.0);
        prop_assert_eq!(classify(ours, d), classify(theirs, d));
    }
}
