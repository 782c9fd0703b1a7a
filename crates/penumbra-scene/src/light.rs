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

impl Light {
    /// Validates and builds a light from vertices in counter-clockwise order seen
    /// from the emitting side. Exactly collinear vertices of a polygon are dropped;
    /// what remains must be exactly planar and strictly convex.
    pub fn new(vertices: Vec<DVec3>) -> Result<Light, LightError> {
        let pred = Predicates::new(Mode::Exact);
        if vertices.is_empty() {
            return Err(LightError::Empty);
        }
        for (i, v) in vertices.iter().enumerate() {
            if !v.is_finite() {
                return Err(LightError::NonFinite { index: i, value: fmt_v(*v) });
            }
        }
        match vertices.len() {
            1 => return Ok(Light { vertices, radiance: 1.0 }),
            2 => {
                if vertices[0] == vertices[1] {
                    return Err(LightError::Degenerate {
                        reason: "the two vertices of the segment light coincide".into(),
                    });
                }
                return Ok(Light { vertices, radiance: 1.0 });
            }
            _ => {}
        }
        // Drop duplicates and exactly collinear vertices until none is left.
        let mut vs = vertices;
        loop {
            let n = vs.len();
            if n < 3 {
                break;
            }
            let drop = (0..n).find(|&i| {
                let (p, c, q) = (vs[(i + n - 1) % n], vs[i], vs[(i + 1) % n]);
                c == p || collinear(&pred, p, c, q)
            });
            match drop {
                Some(i) => {
                    vs.remove(i);
                }
                None => break,
            }
        }
        if vs.len() < 3 {
            return Err(LightError::Degenerate { reason: "the light polygon has zero area".into() });
        }
        let (a, b, c) = (vs[0], vs[1], vs[2]);
        for (i, v) in vs.iter().enumerate().skip(3) {
            if !pred.orient3d(a, b, c, *v).is_zero() {
                return Err(LightError::NotPlanar { index: i, value: fmt_v(*v) });
            }
        }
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
        Ok(Light { vertices: vs, radiance: 1.0 })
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
}
