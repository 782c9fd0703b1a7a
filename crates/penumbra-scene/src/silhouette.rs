//! Tangency and silhouettes (DESIGN §3), decided exactly.

use crate::light::Light;
use glam::DVec3;
use penumbra_geom::{Lin, Predicates, Pt, Sign};

/// Whether a sign vector of wings is tangent: no wing on each strict side, and
/// at least one off the plane.
pub fn tangent_signs(signs: &[Sign]) -> bool {
    let pos = signs.contains(&Sign::Positive);
    let neg = signs.contains(&Sign::Negative);
    (pos || neg) && !(pos && neg)
}

/// `h(p) = orient3d(p, a, b, w)` as a linear form in `p`.
fn wing_form(a: DVec3, b: DVec3, w: DVec3) -> Lin {
    Lin::plane(a, b, w).flipped()
}

/// Whether edge `a b` with the given wing vertices is tangent from point `p`:
/// every wing off `plane(p, a, b)` on one side, at least one off it.
pub fn edge_tangent_from(pred: &Predicates, a: DVec3, b: DVec3, wings: &[DVec3], p: DVec3) -> bool {
    let s: Vec<Sign> = wings.iter().map(|w| pred.orient3d(p, a, b, *w)).collect();
    tangent_signs(&s)
}

/// Whether edge `a b` is a silhouette edge with respect to the light: tangent
/// from at least one light point, and with a part strictly in front of the
/// light's plane. Exact: the light's boundary is walked cell by cell of the
/// arrangement of the wing planes (an unbounded cell that meets the light also
/// meets its boundary).
pub fn edge_silhouette(pred: &Predicates, light: &Light, a: DVec3, b: DVec3, wings: &[DVec3]) -> bool {
    if !(light.in_front(a, pred) || light.in_front(b, pred)) {
        return false;
    }
    let hs: Vec<Lin> = wings.iter().map(|w| wing_form(a, b, *w)).collect();
    let signs_at = |p: DVec3| -> Vec<Sign> { hs.iter().map(|h| h.sign(p, pred)).collect() };
    let vs = light.vertices();
    if vs.len() == 1 {
        return tangent_signs(&signs_at(vs[0]));
    }
    let merge = |at: &[Sign], later: &[Sign]| -> Vec<Sign> {
        at.iter().zip(later).map(|(x, y)| if x.is_zero() { *y } else { *x }).collect()
    };
    for [p0, p1] in light.edges() {
        let s0 = signs_at(p0);
        let s1 = signs_at(p1);
        if tangent_signs(&s0) || tangent_signs(&merge(&s0, &s1)) {
            return true;
        }
        if vs.len() == 2 && tangent_signs(&s1) {
            return true;
        }
        for i in 0..hs.len() {
            if s0[i].as_i8() * s1[i].as_i8() < 0 {
                let c = Pt::cross_known(p0, p1, hs[i], s0[i], s1[i]);
                let sc: Vec<Sign> =
                    hs.iter().enumerate().map(|(j, h)| if j == i { Sign::Zero } else { h.sign_at(&c, pred) }).collect();
                if tangent_signs(&sc) || tangent_signs(&merge(&sc, &s1)) {
                    return true;
                }
            }
        }
    }
    false
}

/// Whether vertex `v` is tangent for the plane through `v`, `p`, `q`: every
/// neighbour off the plane on one side, at least one off it. A degenerate plane
/// (`p`, `q`, `v` collinear) is never tangent.
pub fn vertex_tangent(pred: &Predicates, p: DVec3, q: DVec3, v: DVec3, neighbors: &[DVec3]) -> bool {
    let s: Vec<Sign> = neighbors.iter().map(|n| pred.orient3d(p, q, v, *n)).collect();
    tangent_signs(&s)
}
