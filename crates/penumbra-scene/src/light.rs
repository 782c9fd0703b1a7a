//! The area light: a strictly convex planar polygon, a segment, or a point.

use crate::error::LightError;
use glam::DVec3;
use penumbra_geom::{Lin, Mode, Predicates, Pt, Sign};

/// The light. Vertices run counter-clockwise seen from the emitting side; a
/// polygon light emits into the open half-space in front of its plane, point and
/// segment lights emit in every direction.
#[derive(Clone, Debug, PartialEq)]
pub struct Light {
    vertices: Vec<DVec3>,
    /// Emitted radiance (uniform over the light, the same in every direction).
    radiance: f64,
}

/// The three kinds of light.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LightKind {
    /// One vertex.
    Point,
    /// Two vertices.
    Segment,
    /// Three or more vertices.
    Polygon,
}

fn fmt_v(v: DVec3) -> String {
    format!("({}, {}, {})", v.x, v.y, v.z)
}

/// Whether three points are exactly collinear (all three projections have zero area).
pub(crate) fn collinear(pred: &Predicates, a: DVec3, b: DVec3, c: DVec3) -> bool {
    let pr = |i: usize, j: usize| pred.orient2d([a[i], a[j]], [b[i], b[j]], [c[i], c[j]]).is_zero();
    pr(0, 1) && pr(1, 2) && pr(0, 2)
}

/// What [`Light::fitted`] changed to make a light exactly planar and strictly
/// convex: all zero when the vertices were given exactly so.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct LightFit {
    /// The absolute tolerance used: the relative tolerance × the light's size
    /// (the diagonal of its bounding box).
    pub tolerance: f64,
    /// Largest distance a vertex was moved onto the light's plane.
    pub moved: f64,
    /// Vertices dropped because they lay within the tolerance of the chord of
    /// their neighbours (nearly collinear boundary vertices).
    pub dropped: usize,
    /// The largest distance of a dropped vertex from that chord.
    pub dropped_distance: f64,
}

/// The relative tolerance of [`Light::fitted`] that manifests and bare OBJ
/// files use unless `light_plane_tolerance` says otherwise: a light exported
/// with six decimals is planar to about 1e-6 of its size.
pub const DEFAULT_LIGHT_PLANE_TOLERANCE: f64 = 1e-5;

/// Drops duplicate and exactly collinear consecutive vertices until none is left.
fn drop_exactly_collinear(pred: &Predicates, vs: &mut Vec<DVec3>) {
    loop {
        let n = vs.len();
        if n < 3 {
            return;
        }
        let drop = (0..n).find(|&i| {
            let (p, c, q) = (vs[(i + n - 1) % n], vs[i], vs[(i + 1) % n]);
            c == p || collinear(pred, p, c, q)
        });
        match drop {
            Some(i) => {
                vs.remove(i);
            }
            None => return,
        }
    }
}

/// Distance of `c` from the line through `p` and `q`.
fn chord_distance(p: DVec3, c: DVec3, q: DVec3) -> f64 {
    let d = q - p;
    let l = d.length();
    if l == 0.0 { (c - p).length() } else { (c - p).cross(d).length() / l }
}

/// The polygon's best-fit plane: its centroid and its unit Newell normal.
fn best_fit_plane(vs: &[DVec3]) -> (DVec3, DVec3) {
    let n = vs.len();
    let c = vs.iter().copied().sum::<DVec3>() / n as f64;
    let mut nrm = DVec3::ZERO;
    for k in 0..n {
        let (p, q) = (vs[k] - c, vs[(k + 1) % n] - c);
        nrm += p.cross(q);
    }
    (c, nrm.normalize_or_zero())
}

/// The vertices moved onto a plane close to `(c, n)` so that they are
/// *exactly* coplanar in doubles. With `k` the dominant axis of `n` and
/// `i`, `j` the others, the plane is `w_k = z0 + a (w_i − x0) + b (w_j − y0)`
/// with `a`, `b` (|a|, |b| ≤ 1) rounded to multiples of 2^-p, `x0`, `y0`
/// and each vertex's `w_i`, `w_j` rounded to a grid `g = u·2^p`, and `z0` to
/// `u`, where `u = 2^(e−52)` and `2^e ≥ 2 (max |coordinate| + 4 size)`.
/// Every product `a (w_i − x0)` is then an integer multiple of `u` below
/// 2^50 `u`, every sum one below 2^53 `u`: each projected `w_k` is computed
/// without rounding and lies on the plane in real arithmetic. `p` balances
/// the slope's rounding (2^-p × size) against the grid's (`u`·2^p).
fn project_exactly(vs: &[DVec3], c: DVec3, n: DVec3) -> Vec<DVec3> {
    let k = n.abs().max_position();
    let (i, j) = ((k + 1) % 3, (k + 2) % 3);
    let (lo, hi) = vs.iter().fold((c, c), |(lo, hi), v| (lo.min(*v), hi.max(*v)));
    let size = (hi - lo).length();
    let m = lo.abs().max(hi.abs()).max_element();
    let e = (2.0 * (m + 4.0 * size)).log2().ceil() as i32;
    let u = 2f64.powi(e - 52);
    let p = ((52.0 + (size / 2f64.powi(e)).log2()) / 2.0).floor().clamp(0.0, 26.0) as i32;
    let g = u * 2f64.powi(p);
    let round_to = |x: f64, grid: f64| (x / grid).round() * grid;
    let slope = 2f64.powi(-p);
    let a = round_to(-n[i] / n[k], slope).clamp(-1.0, 1.0);
    let b = round_to(-n[j] / n[k], slope).clamp(-1.0, 1.0);
    let (x0, y0, z0) = (round_to(c[i], g), round_to(c[j], g), round_to(c[k], u));
    vs.iter()
        .map(|v| {
            let (x, y) = (round_to(v[i], g), round_to(v[j], g));
            let mut w = DVec3::ZERO;
            w[i] = x;
            w[j] = y;
            w[k] = z0 + a * (x - x0) + b * (y - y0);
            w
        })
        .collect()
}

impl Light {
    /// Validates and builds a light from vertices in counter-clockwise order seen
    /// from the emitting side. Exactly collinear vertices of a polygon are dropped;
    /// what remains must be exactly planar and strictly convex
    /// ([`Light::fitted`] with tolerance 0).
    pub fn new(vertices: Vec<DVec3>) -> Result<Light, LightError> {
        Light::fitted(vertices, 0.0).map(|(l, _)| l)
    }

    /// Validates and builds a light as [`Light::new`] does, accepting a polygon
    /// that is planar and strictly convex only up to `relative_tolerance` × its
    /// size (as exported files with few decimals are): boundary vertices
    /// within that distance of the chord of their neighbours are dropped, and
    /// when the rest is not exactly planar but within that distance of its
    /// best-fit plane, every vertex is moved onto one exactly representable
    /// plane (see `project_exactly`), once, so that the moved coordinates are
    /// what every exact predicate sees. Returns what was changed. Beyond the
    /// tolerance, the error says by how much.
    pub fn fitted(vertices: Vec<DVec3>, relative_tolerance: f64) -> Result<(Light, LightFit), LightError> {
        let pred = Predicates::new(Mode::Exact);
        if !(relative_tolerance.is_finite() && relative_tolerance >= 0.0) {
            return Err(LightError::Tolerance { value: relative_tolerance.to_string() });
        }
        if vertices.is_empty() {
            return Err(LightError::Empty);
        }
        for (i, v) in vertices.iter().enumerate() {
            if !v.is_finite() {
                return Err(LightError::NonFinite { index: i, value: fmt_v(*v) });
            }
        }
        let mut fit = LightFit::default();
        match vertices.len() {
            1 => return Ok((Light { vertices, radiance: 1.0 }, fit)),
            2 => {
                if vertices[0] == vertices[1] {
                    return Err(LightError::Degenerate {
                        reason: "the two vertices of the segment light coincide".into(),
                    });
                }
                return Ok((Light { vertices, radiance: 1.0 }, fit));
            }
            _ => {}
        }
        let mut vs = vertices;
        drop_exactly_collinear(&pred, &mut vs);
        if vs.len() < 3 {
            return Err(LightError::Degenerate { reason: "the light polygon has zero area".into() });
        }
        let (lo, hi) = vs.iter().fold((vs[0], vs[0]), |(lo, hi), v| (lo.min(*v), hi.max(*v)));
        fit.tolerance = relative_tolerance * (hi - lo).length();
        // Nearly collinear vertices, the closest to its chord first.
        while fit.tolerance > 0.0 && vs.len() > 3 {
            let n = vs.len();
            let (i, d) = (0..n)
                .map(|i| (i, chord_distance(vs[(i + n - 1) % n], vs[i], vs[(i + 1) % n])))
                .min_by(|x, y| x.1.total_cmp(&y.1))
                .expect("a polygon has vertices");
            if d > fit.tolerance {
                break;
            }
            vs.remove(i);
            fit.dropped += 1;
            fit.dropped_distance = fit.dropped_distance.max(d);
        }
        let (a, b, c) = (vs[0], vs[1], vs[2]);
        if let Some(i) = (3..vs.len()).find(|&i| !pred.orient3d(a, b, c, vs[i]).is_zero()) {
            let (centre, normal) = best_fit_plane(&vs);
            let (far, distance) = vs
                .iter()
                .map(|v| (v - centre).dot(normal).abs())
                .enumerate()
                .max_by(|x, y| x.1.total_cmp(&y.1))
                .expect("a polygon has vertices");
            if distance > fit.tolerance || normal == DVec3::ZERO {
                let index = if fit.tolerance > 0.0 { far } else { i };
                return Err(LightError::NotPlanar {
                    index,
                    value: fmt_v(vs[index]),
                    distance: if fit.tolerance > 0.0 { distance } else { (vs[i] - centre).dot(normal).abs() },
                    tolerance: fit.tolerance,
                });
            }
            let moved = project_exactly(&vs, centre, normal);
            fit.moved = vs.iter().zip(&moved).map(|(v, w)| (*v - *w).length()).fold(0.0, f64::max);
            if fit.moved > fit.tolerance {
                return Err(LightError::Unprojectable { moved: fit.moved, tolerance: fit.tolerance });
            }
            vs = moved;
            drop_exactly_collinear(&pred, &mut vs);
            let (a, b, c) = (vs[0], vs[1], vs[2]);
            if vs.len() < 3 || (3..vs.len()).any(|i| !pred.orient3d(a, b, c, vs[i]).is_zero()) {
                return Err(LightError::Unprojectable { moved: fit.moved, tolerance: fit.tolerance });
            }
        }
        let (a, b, c) = (vs[0], vs[1], vs[2]);
        // Strict convexity: every other vertex strictly left of every edge, in the
        // exact projection along the dominant axis of the normal.
        let nrm = (b - a).cross(c - a);
        let ax = nrm.abs().max_position();
        let (i, j) = match ax {
            0 => (1, 2),
            1 => (2, 0),
            _ => (0, 1),
        };
        let p2 = |v: DVec3| [v[i], v[j]];
        let reference = pred.orient2d(p2(a), p2(b), p2(c));
        if reference.is_zero() {
            return Err(LightError::Degenerate { reason: "the light polygon has zero area".into() });
        }
        let n = vs.len();
        for e in 0..n {
            let (p, q) = (vs[e], vs[(e + 1) % n]);
            for (k, r) in vs.iter().enumerate() {
                if k == e || k == (e + 1) % n {
                    continue;
                }
                if pred.orient2d(p2(p), p2(q), p2(*r)) != reference {
                    return Err(LightError::NotConvex {
                        reason: format!("vertex {k} {} is not strictly inside edge {e}–{}", fmt_v(*r), (e + 1) % n),
                    });
                }
            }
        }
        Ok((Light { vertices: vs, radiance: 1.0 }, fit))
    }

    /// The light with radiance `radiance` (default 1): finite and positive.
    pub fn with_radiance(mut self, radiance: f64) -> Result<Light, LightError> {
        if !(radiance.is_finite() && radiance > 0.0) {
            return Err(LightError::Radiance { value: radiance.to_string() });
        }
        self.radiance = radiance;
        Ok(self)
    }

    /// The emitted radiance (1 unless set by the manifest or an MTL `Ke`).
    pub fn radiance(&self) -> f64 {
        self.radiance
    }

    /// The vertices, counter-clockwise seen from the emitting side.
    pub fn vertices(&self) -> &[DVec3] {
        &self.vertices
    }

    /// Point, segment or polygon.
    pub fn kind(&self) -> LightKind {
        match self.vertices.len() {
            1 => LightKind::Point,
            2 => LightKind::Segment,
            _ => LightKind::Polygon,
        }
    }

    /// The light edges `(l_i, l_{i+1})`: none for a point, one for a segment, m for a polygon.
    pub fn edges(&self) -> Vec<[DVec3; 2]> {
        let v = &self.vertices;
        match v.len() {
            1 => Vec::new(),
            2 => vec![[v[0], v[1]]],
            n => (0..n).map(|i| [v[i], v[(i + 1) % n]]).collect(),
        }
    }

    /// The plane of a polygon light as a linear form, positive in front (on the
    /// emitting side); `None` for point and segment lights.
    pub fn plane(&self) -> Option<Lin> {
        (self.vertices.len() >= 3).then(|| Lin::plane(self.vertices[0], self.vertices[1], self.vertices[2]))
    }

    /// Whether `p` is strictly in front of the light (always true for point and
    /// Whether triangle `t` passes through the open light polygon: it has
    /// vertices strictly on both sides of the light's plane and its segment in
    /// that plane meets the polygon's interior (exact; separating axes: the
    /// light's edge lines and the segment's line). Always false for point and
    /// segment lights. Touching the polygon, or lying in its plane, is not
    /// passing through it.
    pub fn pierced_by(&self, t: [DVec3; 3], pred: &Predicates) -> bool {
        let Some(lp) = self.plane() else { return false };
        let s = t.map(|p| lp.sign(p, pred));
        let Some(up) = (0..3).find(|&i| s[i] == Sign::Positive) else { return false };
        if !s.contains(&Sign::Negative) {
            return false;
        }
        // The segment's endpoints: vertices on the plane and edge crossings.
        let mut ends = Vec::with_capacity(2);
        for i in 0..3 {
            let j = (i + 1) % 3;
            if s[i].is_zero() {
                ends.push(Pt::At(t[i]));
            } else if s[i].as_i8() * s[j].as_i8() < 0 {
                ends.push(Pt::cross_known(t[i], t[j], lp, s[i], s[j]));
            }
        }
        let v = &self.vertices;
        let n = v.len();
        // A light edge line with both ends on its closed outer side separates.
        for i in 0..n {
            let (li, lj, lk) = (v[i], v[(i + 1) % n], v[(i + 2) % n]);
            let h = Lin::plane(li, lj, t[up]);
            let inner = h.sign(lk, pred);
            if ends.iter().all(|x| h.sign_at(x, pred) != inner) {
                return false;
            }
        }
        // The segment's line with every light vertex on one closed side separates.
        let tp = Lin::plane(t[0], t[1], t[2]);
        let sides: Vec<Sign> = v.iter().map(|&l| tp.sign(l, pred)).collect();
        sides.contains(&Sign::Positive) && sides.contains(&Sign::Negative)
    }

    /// segment lights, which emit in every direction).
    pub fn in_front(&self, p: DVec3, pred: &Predicates) -> bool {
        match self.vertices.len() {
            1 | 2 => true,
            _ => pred.orient3d(self.vertices[0], self.vertices[1], self.vertices[2], p) == Sign::Positive,
        }
    }

    /// The same light with every vertex mapped by `f` (for transformed scenes);
    /// reverses the order when `flip` so the emitting side stays the same.
    pub fn mapped(&self, f: impl Fn(DVec3) -> DVec3, flip: bool) -> Result<Light, LightError> {
        let mut v: Vec<DVec3> = self.vertices.iter().map(|p| f(*p)).collect();
        if flip {
            v.reverse();
        }
        Light::new(v)?.with_radiance(self.radiance)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn v(x: f64, y: f64, z: f64) -> DVec3 {
        DVec3::new(x, y, z)
    }

    #[test]
    fn valid_square_with_collinear_vertex() {
        let l =
            Light::new(vec![v(0.0, 1.0, 0.0), v(1.0, 1.0, 0.0), v(2.0, 1.0, 0.0), v(2.0, 1.0, 2.0), v(0.0, 1.0, 2.0)])
                .unwrap();
        assert_eq!(l.vertices().len(), 4);
        assert_eq!(l.kind(), LightKind::Polygon);
    }

    #[test]
    fn rejects_bad_lights() {
        assert_eq!(Light::new(vec![]), Err(LightError::Empty));
        assert!(matches!(Light::new(vec![v(0.0, 0.0, 0.0), v(0.0, 0.0, 0.0)]), Err(LightError::Degenerate { .. })));
        assert!(matches!(
            Light::new(vec![v(0.0, 0.0, 0.0), v(1.0, 0.0, 0.0), v(2.0, 0.0, 0.0)]),
            Err(LightError::Degenerate { .. })
        ));
        assert!(matches!(
            Light::new(vec![v(0.0, 0.0, 0.0), v(1.0, 0.0, 0.0), v(1.0, 1.0, 0.0), v(0.0, 1.0, 0.5)]),
            Err(LightError::NotPlanar { index: 3, .. })
        ));
        // A reflex vertex.
        assert!(matches!(
            Light::new(vec![v(0.0, 0.0, 0.0), v(2.0, 0.0, 0.0), v(1.0, 0.5, 0.0), v(2.0, 2.0, 0.0), v(0.0, 2.0, 0.0)]),
            Err(LightError::NotConvex { .. })
        ));
        // A pentagram: every turn has the same sign, but it is not convex.
        let star: Vec<DVec3> = (0..5)
            .map(|k| {
                let a = (k * 2) as f64 * std::f64::consts::TAU / 5.0;
                v(a.cos(), a.sin(), 0.0)
            })
            .collect();
        assert!(matches!(Light::new(star), Err(LightError::NotConvex { .. })));
        assert!(matches!(Light::new(vec![v(f64::NAN, 0.0, 0.0)]), Err(LightError::NonFinite { index: 0, .. })));
    }

    /// A regular octagon of radius `r` around `c` in the plane spanned by
    /// `e1`, `e2`, each coordinate printed with six decimals (as exporters do).
    fn printed_octagon(c: DVec3, e1: DVec3, e2: DVec3, r: f64) -> Vec<DVec3> {
        let six = |x: f64| format!("{x:.6}").parse::<f64>().unwrap();
        (0..8)
            .map(|k| {
                let a = k as f64 * std::f64::consts::TAU / 8.0;
                let p = c + r * (a.cos() * e1 + a.sin() * e2);
                v(six(p.x), six(p.y), six(p.z))
            })
            .collect()
    }

    fn exactly_planar(vs: &[DVec3]) -> bool {
        let pred = Predicates::new(Mode::Exact);
        vs[3..].iter().all(|p| pred.orient3d(vs[0], vs[1], vs[2], *p).is_zero())
    }

    #[test]
    fn a_printed_tilted_light_is_fitted_onto_an_exact_plane() {
        let (e1, e2) = (v(1.0, 0.4, 0.3).normalize(), v(0.2, 0.5, -1.0));
        let e2 = (e2 - e1 * e2.dot(e1)).normalize();
        let oct = printed_octagon(v(0.37, 2.9, -1.1), e1, e2, 0.8);
        assert!(!exactly_planar(&oct), "six decimals are not exactly planar");
        assert!(matches!(Light::new(oct.clone()), Err(LightError::NotPlanar { .. })), "strict is strict");
        let (l, fit) = Light::fitted(oct.clone(), DEFAULT_LIGHT_PLANE_TOLERANCE).unwrap();
        assert_eq!(l.vertices().len(), 8);
        assert!(exactly_planar(l.vertices()), "the fitted vertices are exactly coplanar");
        // Six decimals: each coordinate is within 5e-7 of the true plane's point,
        // so no vertex needs to move more than √3 × 5e-7 plus the fit's rounding.
        assert!(fit.moved > 0.0 && fit.moved < 1e-6, "moved {}", fit.moved);
        for (a, b) in oct.iter().zip(l.vertices()) {
            assert!((*a - *b).length() <= fit.moved);
        }
        assert_eq!(fit.dropped, 0);
        // Exactly planar input is left exactly as it is.
        let flat: Vec<DVec3> = oct.iter().map(|p| v(p.x, 2.5, p.z)).collect();
        let (l, fit) = Light::fitted(flat.clone(), DEFAULT_LIGHT_PLANE_TOLERANCE).unwrap();
        assert_eq!(l.vertices(), &flat[..]);
        assert_eq!(fit.moved, 0.0);
    }

    #[test]
    fn beyond_the_tolerance_the_error_says_by_how_much() {
        let mut sq = vec![v(0.0, 0.0, 0.0), v(1.0, 0.0, 0.0), v(1.0, 1.0, 0.0), v(0.0, 1.0, 0.0)];
        sq[2].z = 1e-3;
        match Light::fitted(sq, 1e-5) {
            Err(e @ LightError::NotPlanar { distance, tolerance, .. }) => {
                // Best-fit plane of a square with one corner raised by h: each
                // corner is h/4 off it.
                assert!((distance - 2.5e-4).abs() < 1e-9, "{distance}");
                // The size is the bounding box's diagonal, √(2 + 1e-6).
                assert!((tolerance - 1e-5 * (2.0f64 + 1e-6).sqrt()).abs() < 1e-18, "{tolerance}");
                assert!(e.to_string().contains("2.500e-4") && e.to_string().contains("light_plane_tolerance"), "{e}");
            }
            other => panic!("{other:?}"),
        }
        assert!(matches!(Light::fitted(vec![v(0.0, 0.0, 0.0)], f64::NAN), Err(LightError::Tolerance { .. })));
        assert!(matches!(Light::fitted(vec![v(0.0, 0.0, 0.0)], -1.0), Err(LightError::Tolerance { .. })));
    }

    #[test]
    fn nearly_collinear_boundary_vertices_are_dropped() {
        // A square with a vertex on its bottom side pushed 1e-9 outwards: strictly
        // convex in exact arithmetic but a sliver; and one pushed inwards: reflex.
        for dy in [-1e-9, 1e-9] {
            let sq = vec![v(0.0, 0.0, 0.0), v(0.5, dy, 0.0), v(1.0, 0.0, 0.0), v(1.0, 1.0, 0.0), v(0.0, 1.0, 0.0)];
            if dy > 0.0 {
                assert!(matches!(Light::new(sq.clone()), Err(LightError::NotConvex { .. })));
            }
            let (l, fit) = Light::fitted(sq, 1e-5).unwrap();
            assert_eq!(l.vertices().len(), 4);
            assert_eq!((fit.dropped, fit.dropped_distance), (1, 1e-9));
            assert_eq!(fit.moved, 0.0);
        }
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig::with_cases(64))]
        /// Any regular polygon of any orientation, of size 0.2 … 200 and
        /// position within 100 of the origin, printed with six decimals, is fitted within the tolerance onto
        /// an exactly planar, strictly convex polygon.
        #[test]
        fn printed_polygons_fit(
            n in 3usize..12, ax in -1.0f64..1.0, ay in -1.0f64..1.0, az in -1.0f64..1.0,
            cx in -1e2f64..1e2, cy in -1e2f64..1e2, cz in -1e2f64..1e2, log_r in -1.0f64..2.0,
        ) {
            let axis = v(ax, ay, az);
            proptest::prop_assume!(axis.length() > 0.1);
            let e1 = axis.any_orthonormal_vector();
            let e2 = axis.normalize().cross(e1);
            let r = 10f64.powf(log_r);
            let six = |x: f64| format!("{x:.6}").parse::<f64>().unwrap();
            let c = v(cx, cy, cz);
            let poly: Vec<DVec3> = (0..n)
                .map(|k| {
                    let a = k as f64 * std::f64::consts::TAU / n as f64;
                    let p = c + r * (a.cos() * e1 + a.sin() * e2);
                    v(six(p.x), six(p.y), six(p.z))
                })
                .collect();
            // Six decimals move each coordinate by at most 5e-7, below the
            // default tolerance for a light of size 0.2 and more.
            let (l, fit) = Light::fitted(poly, DEFAULT_LIGHT_PLANE_TOLERANCE).unwrap();
            proptest::prop_assert!(l.vertices().len() == n);
            proptest::prop_assert!(l.vertices().len() == 3 || exactly_planar(l.vertices()));
            proptest::prop_assert!(fit.moved <= fit.tolerance);
        }
    }
}
