//! Exactly represented linear forms and points.
//!
//! Every decision of the planar-event pipeline is a sign of a polynomial in the
//! *input* coordinates. To keep it so, constructed points are never rounded:
//! a [`Pt`] is either an input point or the point where the line through two
//! input points crosses a plane through input points, held symbolically as
//! `(h(q)·p − h(p)·q) / (h(q) − h(p))`. A [`Lin`] is an affine function
//! `h(x) = ((u₁ − u₀) × (w₁ − w₀)) · (x − p)` whose zero set is a plane through
//! input points. Evaluating a `Lin` at a `Pt`, or the orientation of two `Pt`s
//! about an input point, is then an exact polynomial of degree 6 or 9, which
//! [`Predicates::decide`](crate::Predicates::decide) evaluates with the
//! interval filter and the exact fallback.

use crate::predicates::{Field, Predicates, Sign, V3, cross, diff, dot, orient3d_in};
use glam::DVec3;
use std::cmp::Ordering;

/// The affine function `h(x) = ((u[1] − u[0]) × (w[1] − w[0])) · (x − p)`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Lin {
    /// A point on the zero plane.
    pub p: DVec3,
    /// First spanning direction, as the difference `u[1] − u[0]`.
    pub u: [DVec3; 2],
    /// Second spanning direction, as the difference `w[1] − w[0]`.
    pub w: [DVec3; 2],
}

impl Lin {
    /// The form as a prepared orientation when it is one: `orient3d(p, u₁,
    /// w₁, ·)` (`false`), or `orient3d(p, u₁, w₀, ·)` negated (`true`), as
    /// [`Lin::sign_fast`] reads it; `None` for other forms.
    pub(crate) fn prepared(&self) -> Option<(crate::predicates::PreparedPlane, bool)> {
        use crate::predicates::PreparedPlane;
        if self.u[0] == self.p && self.w[0] == self.p {
            Some((PreparedPlane::new(self.p, self.u[1], self.w[1]), false))
        } else if self.u[0] == self.p && self.w[1] == self.p {
            Some((PreparedPlane::new(self.p, self.u[1], self.w[0]), true))
        } else {
            None
        }
    }

    /// `h(x) = det[b − a, c − a, x − a]`, i.e. `orient3d(a, b, c, x)`: positive in
    /// front of the counter-clockwise triangle `a, b, c`.
    pub fn plane(a: DVec3, b: DVec3, c: DVec3) -> Lin {
        Lin { p: a, u: [a, b], w: [a, c] }
    }

    /// The same plane with the opposite sign.
    pub fn flipped(&self) -> Lin {
        Lin { p: self.p, u: self.u, w: [self.w[1], self.w[0]] }
    }

    /// The normal `(u₁ − u₀) × (w₁ − w₀)` in the field `T`.
    #[inline]
    pub fn normal_in<T: Field>(&self) -> V3<T> {
        cross(&diff::<T>(self.u[1], self.u[0]), &diff::<T>(self.w[1], self.w[0]))
    }

    /// Whether `h(x) = 0` holds by construction: `x` is one of the points the
    /// form is built from (`p`, or the far end of a direction starting at `p`).
    #[inline]
    pub fn vanishes_at(&self, x: DVec3) -> bool {
        x == self.p || (self.u[0] == self.p && x == self.u[1]) || (self.w[0] == self.p && x == self.w[1])
    }

    /// `h(x)` given the normal from [`Lin::normal_in`].
    #[inline]
    pub fn eval_with<T: Field>(&self, n: &V3<T>, x: DVec3) -> T {
        if self.vanishes_at(x) {
            return T::from_f64(0.0);
        }
        dot(n, &diff::<T>(x, self.p))
    }

    /// `h(x)` in the field `T`.
    #[inline]
    pub fn eval_in<T: Field>(&self, x: DVec3) -> T {
        let n = self.normal_in::<T>();
        self.eval_with(&n, x)
    }

    /// The exact sign of `h(x)` (through [`Lin::sign_fast`]'s `orient3d` path
    /// when the form is an orientation of input points).
    pub fn sign(&self, x: DVec3, pred: &Predicates) -> Sign {
        self.sign_fast(x, pred)
    }

    /// The exact sign of `h(x)`, through the `orient3d` fast path when the form
    /// is `orient3d(p, u₁, w₁, x)` (both directions start at `p`).
    #[inline]
    pub fn sign_fast(&self, x: DVec3, pred: &Predicates) -> Sign {
        if self.u[0] == self.p && self.w[0] == self.p {
            pred.orient3d(self.p, self.u[1], self.w[1], x)
        } else if self.u[0] == self.p && self.w[1] == self.p {
            pred.orient3d(self.p, self.u[1], self.w[0], x).flip()
        } else {
            pred.sign_of_expr(|| self.eval_in(x), || self.eval_in(x))
        }
    }

    /// Whether the form is an orientation of four input points
    /// (`orient3d(p, u₁, w₁, x)`, possibly negated).
    #[inline]
    pub fn is_orient(&self) -> bool {
        self.u[0] == self.p && (self.w[0] == self.p || self.w[1] == self.p)
    }

    /// `h(x)` in the field `T` through [`Field::orient3d`] when the form is an
    /// orientation of input points (the fast path of interval filters).
    #[inline]
    pub fn eval_orient<T: Field>(&self, x: DVec3) -> T {
        if self.vanishes_at(x) {
            T::from_f64(0.0)
        } else if self.u[0] == self.p && self.w[0] == self.p {
            T::orient3d(self.p, self.u[1], self.w[1], x)
        } else if self.u[0] == self.p && self.w[1] == self.p {
            T::orient3d(self.p, self.u[1], self.w[0], x).neg()
        } else {
            self.eval_in(x)
        }
    }

    /// The exact sign of `h(x)` at an exact point.
    pub fn sign_at(&self, x: &Pt, pred: &Predicates) -> Sign {
        pred.sign_of_expr(|| lin_at(self, x), || lin_at(self, x))
    }

    /// `h(x)` in floating point (for geometry output, never for decisions).
    pub fn approx(&self, x: DVec3) -> f64 {
        let n = (self.u[1] - self.u[0]).cross(self.w[1] - self.w[0]);
        n.dot(x - self.p)
    }
}

/// An exactly represented point.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Pt {
    /// An input point.
    At(DVec3),
    /// The point of the line through `p` and `q` where `plane` vanishes:
    /// `(h(q)·p − h(p)·q) / (h(q) − h(p))`, with the exact sign of the denominator.
    Cross {
        /// First point of the line (the lexicographically smaller one).
        p: DVec3,
        /// Second point of the line.
        q: DVec3,
        /// The plane.
        plane: Lin,
        /// `sign(h(q) − h(p))`, never zero.
        den: Sign,
    },
}

fn lex(a: DVec3, b: DVec3) -> Ordering {
    a.x.total_cmp(&b.x).then(a.y.total_cmp(&b.y)).then(a.z.total_cmp(&b.z))
}

impl Pt {
    /// The crossing of line `(p, q)` with `plane`, given the exact signs of
    /// `h(p)` and `h(q)`, which must not be equal and not both zero. The two
    /// points are stored in a canonical order, so the same line and plane give
    /// the same `Pt` (and bit-identical floating-point output) from any caller.
    pub fn cross_known(p: DVec3, q: DVec3, plane: Lin, sp: Sign, sq: Sign) -> Pt {
        if sp.is_zero() {
            return Pt::At(p);
        }
        if sq.is_zero() {
            return Pt::At(q);
        }
        debug_assert!(sp != sq, "cross_known needs a sign change");
        // sign(h(q) − h(p)) = sign(h(q)) when the signs are opposite.
        if lex(p, q) == Ordering::Greater {
            Pt::Cross { p: q, q: p, plane, den: sp }
        } else {
            Pt::Cross { p, q, plane, den: sq }
        }
    }

    /// The crossing of the line through `p` and `q` (not parallel to the plane)
    /// with `plane`, wherever it lies on the line.
    pub fn cross_line(p: DVec3, q: DVec3, plane: Lin, pred: &Predicates) -> Option<Pt> {
        Self::cross_line_with(p, q, plane, |x| plane.sign_fast(x, pred), |_, _| None, pred)
    }

    /// [`Pt::cross_line`] with `plane`'s orientation prepared as `pp` (the
    /// same plane, an orientation of the same points): the same point, its
    /// signs through the prepared filter and the denominator's sign
    /// `h(q) − h(p)` from the two prepared values where their bounds prove it.
    pub fn cross_line_prepared(
        p: DVec3,
        q: DVec3,
        plane: Lin,
        pp: &crate::predicates::PreparedPlane,
        pred: &Predicates,
    ) -> Option<Pt> {
        Self::cross_line_with(
            p,
            q,
            plane,
            |x| pred.orient3d_prepared(pp, x),
            |p, q| pred.prepared_difference_sign(pp, p, q),
            pred,
        )
    }

    /// [`Pt::cross_line`] given the plane's exact sign at a point (`side`) and
    /// a filter for the denominator's sign (`den_fast`, `None` when it cannot
    /// tell; exact arithmetic then decides).
    fn cross_line_with(
        p: DVec3,
        q: DVec3,
        plane: Lin,
        side: impl Fn(DVec3) -> Sign,
        den_fast: impl FnOnce(DVec3, DVec3) -> Option<Sign>,
        pred: &Predicates,
    ) -> Option<Pt> {
        // A line through a point of the plane crosses it there: name the
        // crossing by that input point (T-junctions make this common).
        if side(p).is_zero() {
            return (!side(q).is_zero()).then_some(Pt::At(p));
        }
        if side(q).is_zero() {
            return Some(Pt::At(q));
        }
        let (p, q) = if lex(p, q) == Ordering::Greater { (q, p) } else { (p, q) };
        let den = den_fast(p, q).unwrap_or_else(|| pred.sign_of_expr(|| den_in(&plane, p, q), || den_in(&plane, p, q)));
        if den.is_zero() {
            return None;
        }
        Some(Pt::Cross { p, q, plane, den })
    }

    /// The weights `(α, p), (β, q)` with `X · (α + β) = α p + β q`, and the exact
    /// sign of `α + β`.
    #[inline]
    pub fn weights<T: Field>(&self) -> ([(T, DVec3); 2], Sign) {
        match *self {
            Pt::At(p) => ([(T::from_f64(1.0), p), (T::from_f64(0.0), p)], Sign::Positive),
            Pt::Cross { p, q, plane, den } => {
                let hp = plane.eval_orient::<T>(p);
                let hq = plane.eval_orient::<T>(q);
                ([(hq, p), (hp.neg(), q)], den)
            }
        }
    }

    /// The point in floating point (for output and sampling, never for decisions).
    pub fn approx(&self) -> DVec3 {
        match *self {
            Pt::At(p) => p,
            Pt::Cross { p, q, plane, .. } => {
                let hp = plane.approx(p);
                let hq = plane.approx(q);
                let t = hp / (hp - hq);
                if t.is_finite() { p + (q - p) * t } else { 0.5 * (p + q) }
            }
        }
    }
}

fn den_in<T: Field>(plane: &Lin, p: DVec3, q: DVec3) -> T {
    let n = plane.normal_in::<T>();
    dot(&n, &diff::<T>(q, p))
}

/// `h(X) · |den(X)|`: the value of a linear form at an exact point, scaled by a
/// positive factor that depends only on the point.
#[inline]
pub fn lin_at<T: Field>(h: &Lin, x: &Pt) -> T {
    Prepared::new(h).at(x)
}

/// [`lin_at`] from the point's weights computed beforehand ([`Weights::of`]).
pub fn lin_at_weights<T: Field>(h: &Lin, x: &Pt, w: &Weights<T>) -> T {
    Prepared::new(h).at_with(x, || {
        let ([(a, p), (b, q)], sign) = w.parts();
        ([(a.clone(), p), (b.clone(), q)], sign)
    })
}

/// A form ready for repeated evaluation in `T`: orientation forms go through
/// [`Field::orient3d`], other forms keep their normal, computed once.
struct Prepared<'a, T> {
    h: &'a Lin,
    n: Option<V3<T>>,
}

impl<'a, T: Field> Prepared<'a, T> {
    fn new(h: &'a Lin) -> Self {
        Prepared { h, n: (!h.is_orient()).then(|| h.normal_in::<T>()) }
    }

    fn eval(&self, p: DVec3) -> T {
        match &self.n {
            None => self.h.eval_orient::<T>(p),
            Some(n) => self.h.eval_with(n, p),
        }
    }

    /// `h(X) · |den(X)|`.
    fn at(&self, x: &Pt) -> T {
        self.at_with(x, || x.weights::<T>())
    }

    /// `h(X) · |den(X)|`, with the point's weights ([`Pt::weights`]) asked
    /// for only where they are needed.
    fn at_with(&self, x: &Pt, weights: impl FnOnce() -> ([(T, DVec3); 2], Sign)) -> T {
        match x {
            Pt::At(p) => self.eval(*p),
            Pt::Cross { p, q, .. } if self.h.vanishes_at(*p) && self.h.vanishes_at(*q) => T::from_f64(0.0),
            Pt::Cross { .. } => {
                let ([(a, p), (b, q)], den) = weights();
                let v = a.mul(&self.eval(p)).add(&b.mul(&self.eval(q)));
                if den == Sign::Negative { v.neg() } else { v }
            }
        }
    }
}

/// The weights of a point, evaluated once (see [`Pt::weights`]).
#[derive(Clone, Debug)]
pub struct Weights<T> {
    w: [(T, DVec3); 2],
    sign: Sign,
    terms: usize,
}

impl<T: Field> Weights<T> {
    /// The weights `(α, p), (β, q)` and the sign of `α + β`.
    pub fn parts(&self) -> ([(&T, DVec3); 2], Sign) {
        ([(&self.w[0].0, self.w[0].1), (&self.w[1].0, self.w[1].1)], self.sign)
    }

    /// The weights of `x` in the field `T`.
    pub fn of(x: &Pt) -> Self {
        let (w, sign) = x.weights::<T>();
        Weights { w, sign, terms: if matches!(x, Pt::At(_)) { 1 } else { 2 } }
    }
}

/// `det[X − a, Y − a, z − a] · |den(X)| · |den(Y)|`: the orientation of two exact
/// points about the input point `a`, seen against the reference point `z`.
pub fn orient_pts<T: Field>(a: DVec3, x: &Pt, y: &Pt, z: DVec3) -> T {
    orient_weights(a, &Weights::of(x), &Weights::of(y), z)
}

/// [`orient_pts`] from precomputed weights.
pub fn orient_weights<T: Field>(a: DVec3, x: &Weights<T>, y: &Weights<T>, z: DVec3) -> T {
    let (wx, sx, nx) = (&x.w, x.sign, x.terms);
    let (wy, sy, ny) = (&y.w, y.sign, y.terms);
    let mut acc = T::from_f64(0.0);
    for (ax, px) in wx.iter().take(nx) {
        for (ay, py) in wy.iter().take(ny) {
            let d: T = orient3d_in(a, *px, *py, z);
            acc = acc.add(&ax.mul(ay).mul(&d));
        }
    }
    if sx.times(sy) == Sign::Negative { acc.neg() } else { acc }
}

/// One linear constraint on a segment: `h(x) ≥ 0` (or `> 0` when `strict`),
/// where `h` is `lin` (negated when `flip`). `line`, when given, names two input
/// points whose line is where the constraint plane meets the plane the segment
/// lies in, so that a clipped endpoint can be represented exactly.
#[derive(Clone, Copy, Debug)]
pub struct Constraint {
    /// The linear form.
    pub lin: Lin,
    /// Whether the inside is `lin < 0` rather than `lin > 0`.
    pub flip: bool,
    /// Whether the boundary is excluded.
    pub strict: bool,
    /// Two input points spanning the boundary line inside the segment's plane.
    pub line: Option<[DVec3; 2]>,
}

impl Constraint {
    /// Whether the closed triangle lies wholly outside this half-space (every
    /// vertex strictly outside, or on the boundary of a strict constraint), so
    /// that no clip of a segment inside the triangle can be non-empty. Exact.
    pub fn excludes_triangle(&self, tri: &[DVec3; 3], pred: &Predicates) -> bool {
        tri.iter().all(|&x| {
            let s = self.lin.sign_fast(x, pred);
            let s = if self.flip { s.flip() } else { s };
            s == Sign::Negative || (self.strict && s == Sign::Zero)
        })
    }
}

/// One end of a clipped parameter range along a segment `[e0, e1]`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Bound {
    /// The first endpoint (t = 0).
    Start,
    /// The second endpoint (t = 1).
    End,
    /// The crossing with the boundary of constraint `i`, strictly inside.
    Cross(usize),
}

/// The part of a segment satisfying all constraints: `lo ≤ t ≤ hi` (open ends
/// where flagged). Empty parts are never returned.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Clip {
    /// Lower end.
    pub lo: Bound,
    /// Whether the lower end is excluded.
    pub lo_open: bool,
    /// Upper end.
    pub hi: Bound,
    /// Whether the upper end is excluded.
    pub hi_open: bool,
    /// Constraints whose boundary contains the whole clipped part (bit i).
    pub on_boundary: u32,
    /// The part is a single point (`lo` and `hi` coincide, both closed).
    pub point: bool,
}

/// Clips the segment `[e0, e1]` by the constraints, exactly. `None`: the number
/// type could not decide a sign; `Some(None)`: the part is empty.
///
/// `seg_plane`, when the segment lies in a known plane through input points,
/// lets two crossings be recognised as equal without arithmetic: boundaries
/// of two constraints whose lines share an input point `X` cross the segment
/// at the same place exactly when `X` lies in that plane.
pub fn clip_segment<T: Field>(e0: &Pt, e1: &Pt, cons: &[Constraint], seg_plane: Option<&Lin>) -> Option<Option<Clip>> {
    let ab = cons.iter().map(|c| {
        let h = Prepared::new(&c.lin);
        (h.at(e0), h.at(e1))
    });
    clip_values(ab, cons, |x| seg_plane.map(|sp| sp.eval_in::<T>(x)), |_, _| None)
}

/// The clip of a segment from the values of every constraint's form at its two
/// ends (each scaled by a positive factor that depends only on the end), before
/// `flip`, one pair per constraint in order (evaluated lazily: the clip stops
/// at the first constraint that empties it). `plane_at(x)`, when the segment
/// lies in a known plane, evaluates that plane's form at an input point (see
/// [`clip_segment`]). `order_exact(i, j)`, when the number type cannot sign
/// the comparison of the crossings of constraints `i` and `j`, may settle it
/// exactly: the sign of `Aj·Bi − Ai·Bj` of their raw values (before `flip`;
/// any positive scale per end), or `None` to give up.
pub fn clip_values<T: Field>(
    ab_raw: impl IntoIterator<Item = (T, T)>,
    cons: &[Constraint],
    plane_at: impl Fn(DVec3) -> Option<T>,
    order_exact: impl Fn(usize, usize) -> Option<Sign>,
) -> Option<Option<Clip>> {
    debug_assert!(cons.len() <= 32);
    let mut ab: smallvec::SmallVec<[(T, T, Sign); 8]> = smallvec::SmallVec::new();
    let mut lo = (Bound::Start, false);
    let mut hi = (Bound::End, false);
    let mut on_boundary = 0u32;
    let ctx = (cons, &plane_at, &order_exact);
    for (i, (c, (a, b))) in cons.iter().zip(ab_raw).enumerate() {
        let (a, b) = if c.flip { (a.neg(), b.neg()) } else { (a, b) };
        let sa = a.sign()?;
        let sb = b.sign()?;
        use Sign::*;
        let dsign = if sa != Zero { sa } else { sb.flip() };
        ab.push((a, b, dsign));
        match (sa, sb) {
            (Positive, Positive) => {}
            (Positive, Zero) => {
                if c.strict {
                    hi = tighten(&ab, ctx, hi, (Bound::End, true), Ordering::Less)?;
                }
            }
            (Zero, Positive) => {
                if c.strict {
                    lo = tighten(&ab, ctx, lo, (Bound::Start, true), Ordering::Greater)?;
                }
            }
            (Zero, Zero) => {
                if c.strict {
                    return Some(None);
                }
                on_boundary |= 1 << i;
            }
            (Positive, Negative) => hi = tighten(&ab, ctx, hi, (Bound::Cross(i), c.strict), Ordering::Less)?,
            (Negative, Positive) => lo = tighten(&ab, ctx, lo, (Bound::Cross(i), c.strict), Ordering::Greater)?,
            (Zero, Negative) => {
                if c.strict {
                    return Some(None);
                }
                hi = tighten(&ab, ctx, hi, (Bound::Start, false), Ordering::Less)?;
            }
            (Negative, Zero) => {
                if c.strict {
                    return Some(None);
                }
                lo = tighten(&ab, ctx, lo, (Bound::End, false), Ordering::Greater)?;
            }
            (Negative, Negative) => return Some(None),
        }
    }
    let ord = cmp_bound(&ab, lo.0, hi.0, ctx)?;
    let nonempty = match ord {
        Ordering::Less => true,
        Ordering::Equal => !lo.1 && !hi.1,
        Ordering::Greater => false,
    };
    let point = ord == Ordering::Equal;
    Some(nonempty.then_some(Clip { lo: lo.0, lo_open: lo.1, hi: hi.0, hi_open: hi.1, on_boundary, point }))
}

/// The input point two constraint lines share, if any.
fn common_point(a: &Constraint, b: &Constraint) -> Option<DVec3> {
    let (la, lb) = (a.line?, b.line?);
    la.iter().copied().find(|p| lb.contains(p))
}

/// What [`clip_values`] passes down: the constraints, the segment plane's
/// form at input points, the exact order of two crossings.
type Ctx<'a, F, G> = (&'a [Constraint], &'a F, &'a G);

fn cmp_bound<T: Field, F: Fn(DVec3) -> Option<T>, G: Fn(usize, usize) -> Option<Sign>>(
    ab: &[(T, T, Sign)],
    x: Bound,
    y: Bound,
    ctx: Ctx<F, G>,
) -> Option<Ordering> {
    use Bound::*;
    Some(match (x, y) {
        (Start, Start) | (End, End) => Ordering::Equal,
        (Start, _) => Ordering::Less,
        (End, _) => Ordering::Greater,
        (Cross(_), Start) => Ordering::Greater,
        (Cross(_), End) => Ordering::Less,
        (Cross(i), Cross(j)) => {
            if i == j {
                return Some(Ordering::Equal);
            }
            if let Some(x) = common_point(&ctx.0[i], &ctx.0[j])
                && let Some(v) = (ctx.1)(x)
                && v.sign()? == Sign::Zero
            {
                return Some(Ordering::Equal);
            }
            // τ = A / (A − B); sign(τi − τj) = sign(Aj·Bi − Ai·Bj) · σi · σj.
            let (ai, bi, si) = &ab[i];
            let (aj, bj, sj) = &ab[j];
            let v = aj.mul(bi).sub(&ai.mul(bj));
            let sv = match v.sign() {
                Some(sv) => sv,
                None => {
                    // (The values were negated where flipped: so is the product difference.)
                    let raw = (ctx.2)(i, j)?;
                    if ctx.0[i].flip != ctx.0[j].flip { raw.flip() } else { raw }
                }
            };
            match sv.times(*si).times(*sj) {
                Sign::Negative => Ordering::Less,
                Sign::Zero => Ordering::Equal,
                Sign::Positive => Ordering::Greater,
            }
        }
    })
}

/// `new` if it is tighter than `cur` in the direction `tighter` (`Greater` for a
/// lower bound, `Less` for an upper one); on a tie the open end wins.
fn tighten<T: Field, F: Fn(DVec3) -> Option<T>, G: Fn(usize, usize) -> Option<Sign>>(
    ab: &[(T, T, Sign)],
    ctx: Ctx<F, G>,
    cur: (Bound, bool),
    new: (Bound, bool),
    tighter: Ordering,
) -> Option<(Bound, bool)> {
    let o = cmp_bound(ab, new.0, cur.0, ctx)?;
    Some(if o == Ordering::Equal {
        (cur.0, cur.1 || new.1)
    } else if o == tighter {
        new
    } else {
        cur
    })
}

/// [`clip_segment`] decided through the predicate context.
pub fn clip(e0: &Pt, e1: &Pt, cons: &[Constraint], seg_plane: Option<&Lin>, pred: &Predicates) -> Option<Clip> {
    pred.decide(
        || clip_segment::<crate::Interval>(e0, e1, cons, seg_plane),
        || clip_segment::<crate::Expansion>(e0, e1, cons, seg_plane),
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::predicates::{Expansion, Mode};

    fn v(x: f64, y: f64, z: f64) -> DVec3 {
        DVec3::new(x, y, z)
    }

    /// The prepared crossing is the plain one (the same point, the same
    /// denominator sign, the same refusals), in both modes: lattice lines
    /// and planes at three scales, through the plane's points, in the plane,
    /// parallel to it, crossing inside and outside the segment.
    #[test]
    fn prepared_crossing_is_the_plain_one() {
        let mut rnd = crate::test_uniform(53);
        let (mut crosses, mut ats, mut nones) = (0, 0, 0);
        for mode in [Mode::Fast, Mode::Exact] {
            let pred = Predicates::new(mode);
            for i in 0..6000 {
                let s = [1.0, 0.1, 1e5][i % 3];
                let mut pt = || v((rnd() * 3.0).round(), (rnd() * 3.0).round(), (rnd() * 3.0).round()) * s;
                let (a, b, c) = (pt(), pt(), pt());
                let (p, q) = match i % 4 {
                    0 => (a, pt()),
                    1 => (pt(), pt() + (b - a)),
                    _ => (pt(), pt()),
                };
                let plane = Lin::plane(a, b, c);
                let pp = crate::predicates::PreparedPlane::new(a, b, c);
                let want = Pt::cross_line(p, q, plane, &pred);
                assert_eq!(Pt::cross_line_prepared(p, q, plane, &pp, &pred), want, "{a:?} {b:?} {c:?} {p:?} {q:?}");
                match want {
                    Some(Pt::Cross { .. }) => crosses += 1,
                    Some(Pt::At(_)) => ats += 1,
                    None => nones += 1,
                }
            }
        }
        assert!(crosses > 5000 && ats > 500 && nones > 100, "{crosses} {ats} {nones}");
    }

    #[test]
    fn crossing_point_is_canonical_and_exact() {
        let pred = Predicates::new(Mode::Exact);
        let plane = Lin::plane(v(0.0, 0.0, 0.0), v(1.0, 0.0, 0.0), v(0.0, 1.0, 0.0));
        let (p, q) = (v(0.3, 0.1, -1.0), v(0.1, 0.7, 3.0));
        let a = Pt::cross_known(p, q, plane, Sign::Negative, Sign::Positive);
        let b = Pt::cross_known(q, p, plane, Sign::Positive, Sign::Negative);
        assert_eq!(a, b);
        assert_eq!(plane.sign_at(&a, &pred), Sign::Zero);
        let x = a.approx();
        assert!((x.z).abs() < 1e-15);
    }

    /// A number type whose sign is "undecided" for computed values near zero
    /// (as the interval filter is at ties), so that [`clip_values`] must ask
    /// `order_exact` for the order of crossings.
    #[derive(Clone, Debug)]
    struct Fuzzy(f64, bool);

    impl Field for Fuzzy {
        fn from_f64(x: f64) -> Self {
            Fuzzy(x, false)
        }
        fn add(&self, o: &Self) -> Self {
            Fuzzy(self.0 + o.0, true)
        }
        fn sub(&self, o: &Self) -> Self {
            Fuzzy(self.0 - o.0, true)
        }
        fn mul(&self, o: &Self) -> Self {
            Fuzzy(self.0 * o.0, true)
        }
        fn neg(&self) -> Self {
            Fuzzy(-self.0, self.1)
        }
        fn sign(&self) -> Option<Sign> {
            if self.1 && self.0.abs() <= 2.0 { None } else { f64::sign(&self.0) }
        }
        fn approx(&self) -> f64 {
            self.0
        }
    }

    /// The exact order of two crossings asked of `order_exact` (raw values,
    /// before `flip`) settles every clip the filter cannot, to the exact
    /// clip: random constraint values at the segment's ends (small integers,
    /// so crossings often coincide), flipped and strict at random.
    #[test]
    fn exact_crossing_order_settles_the_clip() {
        let mut rnd = crate::test_uniform(7);
        let plane = Lin::plane(v(0.0, 0.0, 0.0), v(1.0, 0.0, 0.0), v(0.0, 1.0, 0.0));
        let (mut asked, mut differ) = (0, 0);
        for _ in 0..20000 {
            // (`test_uniform` is uniform in [−1, 1).)
            let n = 2 + ((rnd() + 1.0) * 2.0) as usize;
            let mut small = || ((rnd() + 1.0) * 4.5).floor() - 4.0;
            let raw: Vec<(f64, f64)> = (0..n).map(|_| (small(), small())).collect();
            let cons: Vec<Constraint> = (0..n)
                .map(|_| Constraint { lin: plane, flip: rnd() < 0.0, strict: rnd() < -0.4, line: None })
                .collect();
            let exact = clip_values::<Expansion>(
                raw.iter().map(|&(a, b)| (Expansion::from_f64(a), Expansion::from_f64(b))),
                &cons,
                |_| None,
                |_, _| None,
            )
            .expect("exact arithmetic decides");
            let calls = std::cell::Cell::new(0);
            let order_exact = |i: usize, j: usize| {
                calls.set(calls.get() + 1);
                let e = |x: f64| Expansion::from_f64(x);
                let ((ai, bi), (aj, bj)) = (raw[i], raw[j]);
                e(aj).mul(&e(bi)).sub(&e(ai).mul(&e(bj))).sign()
            };
            let fuzzy = || raw.iter().map(|&(a, b)| (Fuzzy::from_f64(a), Fuzzy::from_f64(b)));
            let settled = clip_values::<Fuzzy>(fuzzy(), &cons, |_| None, order_exact);
            assert_eq!(settled, Some(exact), "{raw:?} {cons:?}");
            asked += calls.get();
            // Without the exact order the filter gives up, or (had it guessed) would differ.
            if calls.get() > 0 {
                assert_eq!(clip_values::<Fuzzy>(fuzzy(), &cons, |_| None, |_, _| None), None);
                differ += 1;
            }
        }
        assert!(asked > 2000 && differ > 1000, "ties exercised: {asked} asks in {differ} clips");
    }

    #[test]
    fn clip_open_and_closed_ends() {
        let pred = Predicates::new(Mode::Fast);
        // Segment along x from 0 to 4; constraints x ≥ 1 (closed) and x < 3 (open).
        let e0 = Pt::At(v(0.0, 0.0, 0.0));
        let e1 = Pt::At(v(4.0, 0.0, 0.0));
        let ge1 = Lin {
            p: v(1.0, 0.0, 0.0),
            u: [v(0.0, 0.0, 0.0), v(0.0, 1.0, 0.0)],
            w: [v(0.0, 0.0, 0.0), v(0.0, 0.0, 1.0)],
        };
        let lt3 = Lin { p: v(3.0, 0.0, 0.0), u: ge1.u, w: ge1.w };
        let cons = [
            Constraint { lin: ge1, flip: false, strict: false, line: None },
            Constraint { lin: lt3, flip: true, strict: true, line: None },
        ];
        let c = clip(&e0, &e1, &cons, None, &pred).unwrap();
        assert_eq!((c.lo, c.lo_open, c.hi, c.hi_open), (Bound::Cross(0), false, Bound::Cross(1), true));
        assert!(!c.point);
        // x ≥ 3 (closed) and x < 3 (open): empty.
        let cons2 = [
            Constraint { lin: lt3, flip: false, strict: false, line: None },
            Constraint { lin: lt3, flip: true, strict: true, line: None },
        ];
        assert!(clip(&e0, &e1, &cons2, None, &pred).is_none());
        // x ≥ 3 and x ≤ 3: the single point.
        let cons3 = [
            Constraint { lin: lt3, flip: false, strict: false, line: None },
            Constraint { lin: lt3, flip: true, strict: false, line: None },
        ];
        assert!(clip(&e0, &e1, &cons3, None, &pred).is_some_and(|c| c.point));
        // x ≤ 0: the segment's first end alone; x ≤ 4: the whole segment.
        let at = |x: f64| Lin { p: v(x, 0.0, 0.0), u: ge1.u, w: ge1.w };
        let le = |x: f64| [Constraint { lin: at(x), flip: true, strict: false, line: None }];
        let c = clip(&e0, &e1, &le(0.0), None, &pred).unwrap();
        assert_eq!((c.lo, c.hi, c.point), (Bound::Start, Bound::Start, true));
        assert!(clip(&e0, &e1, &le(4.0), None, &pred).is_some_and(|c| !c.point));
    }
}
