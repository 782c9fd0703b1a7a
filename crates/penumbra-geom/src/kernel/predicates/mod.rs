//! Orientation and side predicates in two modes, and the number types they are
//! written against.
//!
//! Every geometric decision of the project goes through a [`Predicates`] value:
//!
//! * [`Mode::Fast`]: a floating-point filter first — Shewchuk's static error
//!   bound for `orient3d`, outward-rounded [`Interval`] arithmetic for composite
//!   predicates — and, only when the filter cannot prove the sign, the exact
//!   [`Expansion`] evaluation. Each such fallback is counted.
//! * [`Mode::Exact`]: every decision evaluated exactly, with `robust::orient3d`
//!   (adaptive exact arithmetic) for plain orientations and [`Expansion`]
//!   arithmetic for composite predicates.
//!
//! Both modes are exact, so they give the same answer on every input whose
//! intermediate values neither overflow nor underflow; the fast mode is the one
//! to run, the exact mode is the reference it is measured against.
//!
//! # Sign convention
//! [`orient3d`](Predicates::orient3d)`(a, b, c, d)` is the sign of
//! `det[b − a, c − a, d − a] = ((b − a) × (c − a)) · (d − a)`: **positive when `d`
//! lies on the side that the normal of the counter-clockwise triangle `a, b, c`
//! points to** ("in front of" it). This is the opposite sign of
//! `robust::orient3d`, which is negated internally.

mod ball;
mod ddball;
mod expansion;
pub(crate) mod interval;
mod rational;

pub use ball::Ball;
pub use ddball::DdBall;
pub use rational::Rational;

pub use expansion::Expansion;
pub use interval::Interval;

use crate::Real;
use glam::DVec3;
use std::sync::atomic::{AtomicU64, Ordering};

/// The sign of an exactly evaluated quantity.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Sign {
    /// Strictly negative.
    Negative,
    /// Exactly zero.
    Zero,
    /// Strictly positive.
    Positive,
}

impl Sign {
    /// −1, 0 or +1.
    #[inline]
    pub fn as_i8(self) -> i8 {
        match self {
            Sign::Negative => -1,
            Sign::Zero => 0,
            Sign::Positive => 1,
        }
    }
    /// The sign of an `i8`.
    #[inline]
    pub fn of_i8(x: i8) -> Sign {
        match x.cmp(&0) {
            std::cmp::Ordering::Less => Sign::Negative,
            std::cmp::Ordering::Equal => Sign::Zero,
            std::cmp::Ordering::Greater => Sign::Positive,
        }
    }
    /// The opposite sign.
    #[inline]
    pub fn flip(self) -> Sign {
        Sign::of_i8(-self.as_i8())
    }
    /// The sign of a product.
    #[inline]
    pub fn times(self, o: Sign) -> Sign {
        Sign::of_i8(self.as_i8() * o.as_i8())
    }
    /// Whether this is [`Sign::Zero`].
    #[inline]
    pub fn is_zero(self) -> bool {
        self == Sign::Zero
    }
}

/// The ring operations a predicate needs, implemented by plain `f64` (the
/// unfiltered baseline, kept for tests), [`Interval`] (the filter) and
/// [`Expansion`] (exact).
pub trait Field: Clone {
    /// The exact value of a double.
    fn from_f64(x: f64) -> Self;
    /// Sum.
    fn add(&self, o: &Self) -> Self;
    /// Difference.
    fn sub(&self, o: &Self) -> Self;
    /// Product.
    fn mul(&self, o: &Self) -> Self;
    /// Negation.
    fn neg(&self) -> Self;
    /// The sign when this number type can prove it, `None` otherwise.
    fn sign(&self) -> Option<Sign>;
    /// A floating-point approximation of the value.
    fn approx(&self) -> f64;

    /// `det[b − a, c − a, d − a]` of input points; number types may override
    /// it with a cheaper evaluation of the same value.
    #[inline]
    fn orient3d(a: DVec3, b: DVec3, c: DVec3, d: DVec3) -> Self {
        orient3d_generic(a, b, c, d)
    }
}

impl Field for f64 {
    fn from_f64(x: f64) -> Self {
        x
    }
    fn add(&self, o: &Self) -> Self {
        self + o
    }
    fn sub(&self, o: &Self) -> Self {
        self - o
    }
    fn mul(&self, o: &Self) -> Self {
        self * o
    }
    fn neg(&self) -> Self {
        -self
    }
    fn sign(&self) -> Option<Sign> {
        if self.is_nan() {
            None
        } else if *self > 0.0 {
            Some(Sign::Positive)
        } else if *self < 0.0 {
            Some(Sign::Negative)
        } else {
            Some(Sign::Zero)
        }
    }
    fn approx(&self) -> f64 {
        *self
    }
}

/// A vector of three field elements.
pub type V3<T> = [T; 3];

/// `a − b` in the field `T` (exact for [`Expansion`]).
#[inline]
pub fn diff<T: Field>(a: DVec3, b: DVec3) -> V3<T> {
    [
        T::from_f64(a.x).sub(&T::from_f64(b.x)),
        T::from_f64(a.y).sub(&T::from_f64(b.y)),
        T::from_f64(a.z).sub(&T::from_f64(b.z)),
    ]
}

/// Cross product in the field `T`.
#[inline]
pub fn cross<T: Field>(u: &V3<T>, w: &V3<T>) -> V3<T> {
    [
        u[1].mul(&w[2]).sub(&u[2].mul(&w[1])),
        u[2].mul(&w[0]).sub(&u[0].mul(&w[2])),
        u[0].mul(&w[1]).sub(&u[1].mul(&w[0])),
    ]
}

/// Dot product in the field `T`.
#[inline]
pub fn dot<T: Field>(u: &V3<T>, w: &V3<T>) -> T {
    u[0].mul(&w[0]).add(&u[1].mul(&w[1])).add(&u[2].mul(&w[2]))
}

/// `det[b − a, c − a, d − a]` in the field `T` (through [`Field::orient3d`]).
#[inline]
pub fn orient3d_in<T: Field>(a: DVec3, b: DVec3, c: DVec3, d: DVec3) -> T {
    T::orient3d(a, b, c, d)
}

/// `det[b − a, c − a, d − a]` evaluated with the field's own operations.
#[inline]
pub fn orient3d_generic<T: Field>(a: DVec3, b: DVec3, c: DVec3, d: DVec3) -> T {
    let u = diff::<T>(b, a);
    let w = diff::<T>(c, a);
    let x = diff::<T>(d, a);
    dot(&cross(&u, &w), &x)
}

/// Which arithmetic decides the signs.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Default)]
pub enum Mode {
    /// Floating-point filter, exact fallback when the filter is inconclusive.
    #[default]
    Fast,
    /// Every decision evaluated exactly.
    Exact,
    /// **Not robust — a test baseline only.** Plain floating point without any
    /// filter or fallback: `orient3d` is the sign of the rounded determinant,
    /// composite predicates the sign of the rounded value. The hard-case suite
    /// shows that it gets degenerate configurations wrong.
    UnfilteredF64,
}

impl Mode {
    /// The name used on the command line and in reports: `fast` or `exact`.
    pub fn name(self) -> &'static str {
        match self {
            Mode::Fast => "fast",
            Mode::Exact => "exact",
            Mode::UnfilteredF64 => "unfiltered-f64",
        }
    }
}

impl std::str::FromStr for Mode {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "fast" => Ok(Mode::Fast),
            "exact" => Ok(Mode::Exact),
            "unfiltered-f64" => Ok(Mode::UnfilteredF64),
            other => Err(format!("unknown predicate mode `{other}` (expected `fast` or `exact`)")),
        }
    }
}

/// The predicate context: a [`Mode`] and the count of filter fallbacks.
///
/// Shared by reference between threads; the counter is atomic and only touched
/// on a fallback, so it costs nothing on the common path.
#[derive(Debug, Default)]
pub struct Predicates {
    mode: Mode,
    fallbacks: AtomicU64,
}

/// The plane of three points prepared for many [`Predicates::orient3d_prepared`]
/// tests: the floating-point normal `(b − a) × (c − a)` and, per component,
/// the sum of the magnitudes of its two products. The default is the plane
/// of three points at the origin (zero normal: every orientation zero).
#[derive(Clone, Copy, Debug, Default)]
pub struct PreparedPlane {
    pts: [DVec3; 3],
    n: DVec3,
    perm: DVec3,
}

impl PreparedPlane {
    /// The plane through `a`, `b`, `c` (in that order: the sign convention of
    /// [`Predicates::orient3d`]).
    pub fn new(a: DVec3, b: DVec3, c: DVec3) -> Self {
        Self::with_directions([a, b, c], b - a, c - a)
    }

    /// The filter of `(u × w) · (d − pts[0])` for directions `u`, `w`
    /// computed by one rounded difference per coordinate.
    fn with_directions(pts: [DVec3; 3], u: DVec3, w: DVec3) -> Self {
        let pr = [u.y * w.z, u.z * w.y, u.z * w.x, u.x * w.z, u.x * w.y, u.y * w.x];
        PreparedPlane {
            pts,
            n: DVec3::new(pr[0] - pr[1], pr[2] - pr[3], pr[4] - pr[5]),
            perm: DVec3::new(pr[0].abs() + pr[1].abs(), pr[2].abs() + pr[3].abs(), pr[4].abs() + pr[5].abs()),
        }
    }

    /// The floating-point determinant with `d` and its error bound
    /// ([`PREPARED_ERRBOUND`], [`PREPARED_ABS`]): the exact value lies within
    /// `bound` of `value`.
    #[inline]
    pub(crate) fn value_bound(&self, d: DVec3) -> (f64, f64) {
        let e = d - self.pts[0];
        let v = (self.n.x * e.x + self.n.y * e.y) + self.n.z * e.z;
        let perm = (self.perm.x * e.x.abs() + self.perm.y * e.y.abs()) + self.perm.z * e.z.abs();
        (v, PREPARED_ERRBOUND * perm + PREPARED_ABS)
    }
}

/// Up to [`PreparedBatch::LANES`] prepared planes laid out coordinate by
/// coordinate, so that their values at one point are found together (the
/// loops vectorise): each lane's value and bound are bit for bit those of
/// [`PreparedPlane::value_bound`] (the same operations in the same order).
/// Unused lanes hold the zero plane (value 0, bound [`PREPARED_ABS`]).
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct PreparedBatch {
    base: [[f64; Self::LANES]; 3],
    n: [[f64; Self::LANES]; 3],
    perm: [[f64; Self::LANES]; 3],
}

impl PreparedBatch {
    /// Lanes: three 256-bit vectors of doubles.
    pub(crate) const LANES: usize = 12;

    /// The batch of `planes` (at most [`Self::LANES`]).
    pub(crate) fn new<'a>(planes: impl IntoIterator<Item = &'a PreparedPlane>) -> Self {
        let mut b = PreparedBatch::default();
        for (i, p) in planes.into_iter().enumerate() {
            assert!(i < Self::LANES, "a prepared batch holds at most {} planes", Self::LANES);
            for c in 0..3 {
                b.base[c][i] = p.pts[0][c];
                b.n[c][i] = p.n[c];
                b.perm[c][i] = p.perm[c];
            }
        }
        b
    }

    /// Every lane's [`PreparedPlane::value_bound`] at `d`.
    #[inline]
    pub(crate) fn values_bounds(&self, d: DVec3) -> ([f64; Self::LANES], [f64; Self::LANES]) {
        let (mut v, mut bound) = ([0.0; Self::LANES], [0.0; Self::LANES]);
        for i in 0..Self::LANES {
            let (ex, ey, ez) = (d.x - self.base[0][i], d.y - self.base[1][i], d.z - self.base[2][i]);
            v[i] = (self.n[0][i] * ex + self.n[1][i] * ey) + self.n[2][i] * ez;
            let perm = (self.perm[0][i] * ex.abs() + self.perm[1][i] * ey.abs()) + self.perm[2][i] * ez.abs();
            bound[i] = PREPARED_ERRBOUND * perm + PREPARED_ABS;
        }
        (v, bound)
    }
}

/// The floating-point filter of a general linear form `h(x) = ((u₁ − u₀) ×
/// (w₁ − w₀)) · (x − p)` (the forms of [`crate::exact::Lin`] that are not
/// orientations of input points): the same arithmetic and error bound as
/// [`PreparedPlane`]'s (three rounded differences, the normal's products and
/// difference, the dot product), with no exact fallback of its own.
#[derive(Clone, Copy, Debug)]
pub struct FormFilter(PreparedPlane);

impl FormFilter {
    /// The filter of the form through `p` spanned by `u[1] − u[0]` and `w[1] − w[0]`.
    pub fn new(p: DVec3, u: [DVec3; 2], w: [DVec3; 2]) -> Self {
        FormFilter(PreparedPlane::with_directions([p; 3], u[1] - u[0], w[1] - w[0]))
    }

    /// The sign of `h(x)` when the filter proves it, in [`Mode::Fast`] only
    /// (`None` otherwise: the caller decides exactly, as without the filter).
    #[inline]
    pub fn sign(&self, pred: &Predicates, x: DVec3) -> Option<Sign> {
        let (v, bound) = self.0.value_bound(x);
        pred.filter_sign(v, bound)
    }

    /// The prepared plane whose value is `h` (for [`PreparedBatch`]).
    pub(crate) fn plane(&self) -> &PreparedPlane {
        &self.0
    }

    /// `h(x)` as a ball, when the filter proves its sign (mode-independent:
    /// a filter value; [`Ball::orient3d_prepared`] over the form's directions).
    #[inline]
    pub fn ball(&self, x: DVec3) -> Option<Ball> {
        Ball::orient3d_prepared(&self.0, x)
    }
}

/// The sign of a value known within `bound` of `v`, when the bound excludes
/// zero (`None` for a NaN).
#[inline]
fn sign_beyond(v: f64, bound: f64) -> Option<Sign> {
    if v > bound {
        Some(Sign::Positive)
    } else if -v > bound {
        Some(Sign::Negative)
    } else {
        None
    }
}

/// The relative error bound of [`Predicates::orient3d_prepared`]'s filter.
/// Each of the six terms `±uᵢ wⱼ eₖ` of the determinant passes through at most
/// eight roundings (three differences, two products, the subtraction in the
/// normal, two additions), so the computed value is within `γ₈ P` of the
/// exact one, `P` the sum of the terms' magnitudes and `γ₈ = 8ε / (1 − 8ε)`,
/// ε = 2⁻⁵³; `P` computed from the rounded products and differences is at
/// least `P (1 − γ₆)`. `16ε` covers both with room.
const PREPARED_ERRBOUND: f64 = 8.0 * f64::EPSILON;

/// An absolute floor under that bound: below normal magnitudes the relative
/// bound fails (gradual underflow), and such points go to the full predicate.
const PREPARED_ABS: f64 = 1e-290;

/// Shewchuk's `o3derrboundA`: `(7 + 56ε)ε` with ε = 2⁻⁵³.
const O3D_ERRBOUND_A: f64 = (7.0 + 56.0 * (f64::EPSILON / 2.0)) * (f64::EPSILON / 2.0);

impl Predicates {
    /// A context in the given mode.
    pub fn new(mode: Mode) -> Self {
        Predicates { mode, fallbacks: AtomicU64::new(0) }
    }

    /// The mode.
    pub fn mode(&self) -> Mode {
        self.mode
    }

    /// How many decisions the fast filter could not settle and sent to exact
    /// arithmetic (always 0 in [`Mode::Exact`]).
    pub fn fallbacks(&self) -> u64 {
        self.fallbacks.load(Ordering::Relaxed)
    }

    #[inline]
    fn count_fallback(&self) {
        self.fallbacks.fetch_add(1, Ordering::Relaxed);
    }

    /// [`Predicates::orient3d`] of the prepared plane's three points and `d`
    /// (the same sign): in [`Mode::Fast`] a filter on the plane's normal,
    /// computed once, settles most points with a dot product; the others, and
    /// every point in the other modes, go to [`Predicates::orient3d`].
    #[inline]
    pub fn orient3d_prepared(&self, p: &PreparedPlane, d: DVec3) -> Sign {
        if self.mode == Mode::Fast {
            let (v, bound) = p.value_bound(d);
            if let Some(s) = sign_beyond(v, bound) {
                return s;
            }
        }
        let [a, b, c] = p.pts;
        self.orient3d(a, b, c, d)
    }

    /// The sign of a value known within `bound` of `v`, in [`Mode::Fast`]
    /// when the bound excludes zero; `None` otherwise (the caller decides
    /// exactly, as without the filter).
    #[inline]
    fn filter_sign(&self, v: f64, bound: f64) -> Option<Sign> {
        if self.mode == Mode::Fast { sign_beyond(v, bound) } else { None }
    }

    /// The sign of [`Predicates::orient3d`] of the prepared plane's points and
    /// every point within distance `r` of `c`, when the fast filter proves it
    /// ([`Mode::Fast`] only; `None` otherwise, and in the other modes, so the
    /// caller decides as it would without this filter). The determinant is
    /// affine in its last point with gradient the exact normal, so its value
    /// anywhere in the ball is that at `c` (within the prepared bound) plus at
    /// most `|n| r`; the computed normal is within `8ε` of its terms'
    /// magnitudes of the exact one.
    #[inline]
    pub fn orient3d_prepared_ball(&self, p: &PreparedPlane, c: DVec3, r: f64) -> Option<Sign> {
        if r.is_nan() || r < 0.0 {
            return None;
        }
        let (v, bound) = p.value_bound(c);
        let grow = (p.n.length() + PREPARED_ERRBOUND * p.perm.length()) * r;
        self.filter_sign(v, (bound + grow) * (1.0 + 1e-12))
    }

    /// The sign of `orient(q) − orient(p)` for the prepared plane (the form's
    /// change from `p` to `q`), when the two prepared values' bounds prove
    /// it ([`Mode::Fast`] only; `None` otherwise).
    #[inline]
    pub fn prepared_difference_sign(&self, pp: &PreparedPlane, p: DVec3, q: DVec3) -> Option<Sign> {
        let ((vp, bp), (vq, bq)) = (pp.value_bound(p), pp.value_bound(q));
        let d = vq - vp;
        // The exact difference is within bp + bq of vq − vp, which d rounds.
        self.filter_sign(d, (bp + bq + d.abs() * f64::EPSILON) * (1.0 + 2.0 * f64::EPSILON))
    }

    /// The sign of `det[b − a, c − a, d − a]`; see the module docs for the
    /// convention (positive: `d` in front of the counter-clockwise `a, b, c`).
    #[inline]
    pub fn orient3d(&self, a: DVec3, b: DVec3, c: DVec3, d: DVec3) -> Sign {
        match self.mode {
            Mode::Fast => {
                let (det, bound) = orient3d_bounded(a, b, c, d);
                if det > bound {
                    Sign::Positive
                } else if -det > bound {
                    Sign::Negative
                } else if det.is_finite() && bound == 0.0 {
                    // Every product was exactly zero.
                    Sign::Zero
                } else if d == a || d == b || d == c || a == b || a == c || b == c {
                    // Two equal points: a zero or a repeated column, exactly
                    // zero without arithmetic (a face's own vertex, edges
                    // sharing an end — most of the undecided cases).
                    Sign::Zero
                } else if let Some(s) = axis_edge_orient3d(a, b, c, d) {
                    // (An edge parallel to an axis: exact without expansions.)
                    s
                } else {
                    self.count_fallback();
                    robust_orient3d(a, b, c, d)
                }
            }
            Mode::Exact => robust_orient3d(a, b, c, d),
            Mode::UnfilteredF64 => {
                let (v, _) = orient3d_bounded(a, b, c, d);
                sign_of(v)
            }
        }
    }

    /// The sign of the 2D orientation of `a, b, c`: positive when counter-clockwise.
    #[inline]
    pub fn orient2d(&self, a: [Real; 2], b: [Real; 2], c: [Real; 2]) -> Sign {
        let v = robust::orient2d(
            robust::Coord { x: a[0], y: a[1] },
            robust::Coord { x: b[0], y: b[1] },
            robust::Coord { x: c[0], y: c[1] },
        );
        sign_of(v)
    }

    /// Runs a composite predicate: in fast mode first with a filter number
    /// type ([`Ball`] or [`Interval`]) and, when some sign it needed was
    /// undecided, again with [`Expansion`] (counted as one fallback); in exact
    /// mode with [`Expansion`] directly. `eval_interval` and `eval_exact` must
    /// be the same generic function instantiated at the two types.
    #[inline]
    pub fn decide<R>(&self, eval_interval: impl FnOnce() -> Option<R>, eval_exact: impl FnOnce() -> Option<R>) -> R {
        match self.mode {
            Mode::Fast => {
                if let Some(r) = eval_interval() {
                    return r;
                }
                self.count_fallback();
            }
            Mode::UnfilteredF64 => {
                // The baseline: signs of rounded values, no proof.
                let r = UNFILTERED.with(|u| {
                    u.set(true);
                    let r = eval_interval();
                    u.set(false);
                    r
                });
                if let Some(r) = r {
                    return r;
                }
            }
            Mode::Exact => {}
        }
        eval_exact().expect("exact expansion arithmetic always decides a sign")
    }

    /// A filter value (an interval or a ball) the filter could not sign, made
    /// exact where its value is zero: in fast mode, `is_zero()` (an exact
    /// test of whether the value is zero, e.g. the sign of the same
    /// expression in [`Expansion`]) is evaluated, counted as one fallback,
    /// and a zero returns the point 0, so
    /// that a composite predicate built on it stays decidable; any other value
    /// returns `v` unchanged (the composite then falls back as a whole). Signed
    /// values and the other modes return `v`.
    #[inline]
    pub fn zero_refined<T: Field>(&self, v: T, is_zero: impl FnOnce() -> bool) -> T {
        if self.mode != Mode::Fast || v.sign().is_some() {
            return v;
        }
        self.count_fallback();
        if is_zero() { T::from_f64(0.0) } else { v }
    }

    /// The exact sign of `exact()`, for a value whose filtered sign was
    /// undecided (counted as a fallback).
    pub fn sign_refined(&self, exact: impl FnOnce() -> Expansion) -> Sign {
        self.count_fallback();
        exact().sign().expect("exact expansion arithmetic always decides a sign")
    }

    /// The exact sign of a generic expression; see [`Predicates::decide`].
    #[inline]
    pub fn sign_of_expr(&self, eval_filter: impl FnOnce() -> Ball, eval_exact: impl FnOnce() -> Expansion) -> Sign {
        self.decide(|| eval_filter().sign(), || eval_exact().sign())
    }
}

/// `det[b − a, c − a, d − a]` in a filter number type: the exact zero when
/// every product of the floating-point determinant is zero, else `around(v,
/// err)` (the value and Shewchuk's bound) when that signs it, else the
/// generic evaluation over the exact differences when that signs it (it can
/// prove a zero of products that cancel exactly), else `around(v, err)`.
#[inline]
pub(crate) fn orient3d_filtered<T: Field>(
    a: DVec3,
    b: DVec3,
    c: DVec3,
    d: DVec3,
    around: impl FnOnce(f64, f64) -> T,
) -> T {
    let (v, err) = orient3d_bounded(a, b, c, d);
    if err == 0.0 {
        return T::from_f64(v);
    }
    let fast = around(v, err);
    if fast.sign().is_some() {
        return fast;
    }
    let slow: T = orient3d_generic(a, b, c, d);
    if slow.sign().is_some() { slow } else { fast }
}

/// The sign a filter number type gives an undecided value `m` (its
/// midpoint): the rounded value's sign, unproven, in the unfiltered
/// baseline ([`Mode::UnfilteredF64`]); `None` otherwise.
#[inline]
pub(crate) fn unfiltered_sign(m: f64) -> Option<Sign> {
    UNFILTERED.with(|u| u.get()).then(|| sign_of(m))
}

/// `det[b − a, c − a, d − a]` in floating point with Shewchuk's absolute error
/// bound: an interval that contains the exact value.
#[inline]
pub(crate) fn orient3d_bounded(a: DVec3, b: DVec3, c: DVec3, d: DVec3) -> (f64, f64) {
    let (ad, bd, cd) = (a - d, b - d, c - d);
    let (bdxcdy, cdxbdy) = (bd.x * cd.y, cd.x * bd.y);
    let (cdxady, adxcdy) = (cd.x * ad.y, ad.x * cd.y);
    let (adxbdy, bdxady) = (ad.x * bd.y, bd.x * ad.y);
    let det = ad.z * (bdxcdy - cdxbdy) + bd.z * (cdxady - adxcdy) + cd.z * (adxbdy - bdxady);
    let perm = (bdxcdy.abs() + cdxbdy.abs()) * ad.z.abs()
        + (cdxady.abs() + adxcdy.abs()) * bd.z.abs()
        + (adxbdy.abs() + bdxady.abs()) * cd.z.abs();
    // det[a−d, b−d, c−d] = −det[b−a, c−a, d−a].
    (-det, O3D_ERRBOUND_A * perm)
}

thread_local! {
    /// Set while a composite predicate runs in [`Mode::UnfilteredF64`]: interval
    /// signs are then taken from the rounded midpoint, without proof.
    pub(crate) static UNFILTERED: std::cell::Cell<bool> = const { std::cell::Cell::new(false) };
}

/// The sign of a non-NaN double.
#[inline]
pub(super) fn sign_of(v: f64) -> Sign {
    if v > 0.0 {
        Sign::Positive
    } else if v < 0.0 {
        Sign::Negative
    } else {
        Sign::Zero
    }
}

/// The exact sign of `det[b − a, c − a, d − a]` when two of the four points
/// differ in one coordinate `k` only (an edge parallel to an axis: the
/// vertical edges of extruded walls and furniture, where most undecided
/// cases of architectural scenes lie). With the points permuted to
/// `(p, q, r, s)`, `q − p = Δ e_k` (the permutation's sign applied), the
/// determinant is `Δ · orient2d(p, r, s)` in the next two coordinates,
/// cyclically (`(y, z)` for `x`, `(z, x)` for `y`, `(x, y)` for `z`); the
/// sign of a rounded difference is the sign of the difference, and `orient2d`
/// is exact. `None` when no two points are so placed.
fn axis_edge_orient3d(a: DVec3, b: DVec3, c: DVec3, d: DVec3) -> Option<Sign> {
    // The pairs, each with the other two points in the order that makes the
    // permutation (pair, others) of (a, b, c, d) even, or odd (`true`).
    let arrangements = [
        ([a, b, c, d], false),
        ([a, c, b, d], true),
        ([a, d, b, c], false),
        ([b, c, a, d], false),
        ([b, d, a, c], true),
        ([c, d, a, b], false),
    ];
    for ([p, q, r, s], odd) in arrangements {
        let same = [p.x == q.x, p.y == q.y, p.z == q.z];
        let k = match same {
            [false, true, true] => 0,
            [true, false, true] => 1,
            [true, true, false] => 2,
            _ => continue,
        };
        let (i, j) = ((k + 1) % 3, (k + 2) % 3);
        let pt = |x: DVec3| robust::Coord { x: x[i], y: x[j] };
        let s = sign_of(q[k] - p[k]).times(sign_of(robust::orient2d(pt(p), pt(r), pt(s))));
        return Some(if odd { s.flip() } else { s });
    }
    None
}

#[inline]
fn robust_orient3d(a: DVec3, b: DVec3, c: DVec3, d: DVec3) -> Sign {
    let c3 = |p: DVec3| robust::Coord3D { x: p.x, y: p.y, z: p.z };
    // robust is positive when d is below the counter-clockwise a, b, c: negate.
    sign_of(robust::orient3d(c3(a), c3(b), c3(c), c3(d))).flip()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The ball filter's sign is the exact sign at every point of the ball:
    /// planes through rounded points, balls near and across them (radii up to
    /// past the distance to the plane), checked at the centre and at points
    /// of the ball towards and away from the plane and in random directions;
    /// undecided across the plane, and always undecided outside the fast mode.
    #[test]
    fn ball_filter_sign_holds_in_the_whole_ball() {
        let mut rnd = crate::test_uniform(23);
        let exact = Predicates::new(Mode::Exact);
        let fast = Predicates::new(Mode::Fast);
        let (mut decided, mut across) = (0, 0);
        for i in 0..20000 {
            let scale = [1.0, 1e-3, 1e3][i % 3];
            let mut pt = || DVec3::new(rnd(), rnd(), rnd()) * scale + DVec3::splat(0.1 * scale);
            let (a, b, c) = (pt(), pt(), pt());
            let pp = PreparedPlane::new(a, b, c);
            let Some(n) = (b - a).cross(c - a).try_normalize() else { continue };
            // A centre at distance t from the plane, a radius around t.
            let t = rnd() * scale * [1e-1, 1e-6, 1e-12][i % 5 % 3];
            let centre = a + (b - a) * rnd().abs() + (c - a) * rnd().abs() * 0.5 + n * t;
            let r = t.abs() * (1.0 + rnd()) * [1.0, 0.5, 1.1][i % 7 % 3];
            assert_eq!(exact.orient3d_prepared_ball(&pp, centre, r), None);
            let got = fast.orient3d_prepared_ball(&pp, centre, r);
            let mut probes = vec![centre, centre + n * (r * 0.999_999), centre - n * (r * 0.999_999)];
            for _ in 0..4 {
                let d = DVec3::new(rnd(), rnd(), rnd()).normalize_or_zero();
                probes.push(centre + d * (r * rnd().abs() * 0.999_999));
            }
            let signs: Vec<Sign> = probes.iter().map(|&x| exact.orient3d(a, b, c, x)).collect();
            if let Some(s) = got {
                decided += 1;
                assert!(signs.iter().all(|&e| e == s), "{a:?} {b:?} {c:?} {centre:?} {r:e}: {s:?} vs {signs:?}");
            } else if signs.iter().any(|&e| e != signs[0]) {
                across += 1;
            }
        }
        assert!(decided > 5000 && across > 1000, "{decided} {across}");
    }

    /// The axis-edge shortcut is the exact sign: lattice points where some
    /// pair differs in one coordinate only (every pair and axis in turn, the
    /// others random, coplanar configurations among them), scaled so that
    /// rounding happens, against the expansion predicate; `None` when no
    /// pair is axis-parallel.
    #[test]
    fn axis_edge_orientation_is_exact() {
        let mut rnd = crate::test_uniform(11);
        let mut lattice = || (rnd() * 4.0).round() - 2.0;
        let pairs = [(0, 1), (0, 2), (0, 3), (1, 2), (1, 3), (2, 3)];
        let (mut decided, mut zero) = (0, 0);
        for i in 0..30000 {
            let mut p: Vec<DVec3> = (0..4).map(|_| DVec3::new(lattice(), lattice(), lattice())).collect();
            let (u, v) = pairs[i % 6];
            let k = (i / 6) % 3;
            let mut q = p[u];
            q[k] = lattice();
            if q[k] == p[u][k] {
                q[k] += 1.0;
            }
            p[v] = q;
            let s = 1.0 + 1e-3 * (i % 7) as f64;
            let [a, b, c, d] = [p[0] * s, p[1] * s, p[2] * s, p[3] * s];
            if let Some(got) = axis_edge_orient3d(a, b, c, d) {
                assert_eq!(got, robust_orient3d(a, b, c, d), "{a} {b} {c} {d}");
                decided += 1;
                zero += usize::from(got.is_zero());
            }
        }
        assert!(decided > 29000 && zero > 1500 && decided - zero > 3000, "{zero} zero of {decided}");
        let (a, b, c) = (DVec3::new(0.0, 0.0, 1.0), DVec3::new(1.0, 2.0, 2.0), DVec3::new(3.0, 1.0, 3.0));
        assert_eq!(axis_edge_orient3d(a, b, c, DVec3::new(2.0, 3.0, 5.0)), None);
    }

    /// The prepared-plane filter gives the exact sign: random planes and
    /// points, points exactly on the plane (integer lattice points of integer
    /// planes, at several scales), their nearest neighbours off it, and a
    /// degenerate triangle; its filter settles most of the random ones.
    #[test]
    fn prepared_plane_orientation_is_exact() {
        let exact = Predicates::new(Mode::Exact);
        let fast = Predicates::new(Mode::Fast);
        let mut rnd = crate::test_uniform(0x1234_5678_9abc_def1u64);
        let mut cases = 0;
        // The prepared ball, where it is given, holds the exact value.
        let mut balls = 0;
        let mut holds = |a: DVec3, b: DVec3, c: DVec3, d: DVec3, pl: &PreparedPlane| {
            if let Some(ball) = Ball::orient3d_prepared(pl, d) {
                let v: Expansion = orient3d_generic(a, b, c, d);
                let (m, r) = (Expansion::from_f64(ball.m), Expansion::from_f64(ball.r));
                assert!(v.sub(&m.sub(&r)).sign() != Some(Sign::Negative), "{a} {b} {c} {d}");
                assert!(m.add(&r).sub(&v).sign() != Some(Sign::Negative), "{a} {b} {c} {d}");
                assert!(ball.sign().is_some_and(|s| !s.is_zero()));
                balls += 1;
            }
        };
        for scale in [1e-200, 1e-3, 1.0, 7.0, 1e5, 1e200] {
            for _ in 0..2000 {
                let mut p = || DVec3::new(rnd(), rnd(), rnd()) * scale;
                let (a, b, c) = (p(), p(), p());
                let pl = PreparedPlane::new(a, b, c);
                for d in [p(), a, b, c, (a + b) * 0.5, a.with_x(a.x.next_up())] {
                    assert_eq!(fast.orient3d_prepared(&pl, d), exact.orient3d(a, b, c, d), "{a} {b} {c} {d}");
                    assert_eq!(exact.orient3d_prepared(&pl, d), exact.orient3d(a, b, c, d));
                    holds(a, b, c, d, &pl);
                    cases += 1;
                }
                // An integer plane x + 2y + 3z = k and lattice points on it.
                let q = |x: f64, y: f64, k: f64| DVec3::new(x, y, (k - x - 2.0 * y) / 3.0);
                let k = 3.0 * (rnd() * 100.0).round();
                let mut r = |m: f64| (rnd() * m).round() * 3.0;
                let (a, b, c, d) =
                    (q(r(50.0), r(50.0), k), q(r(50.0), r(50.0), k), q(r(50.0), r(50.0), k), q(r(50.0), r(50.0), k));
                let s = scale.clamp(1e-3, 1e5);
                let (a, b, c, d) = (a * s, b * s, c * s, d * s);
                let pl = PreparedPlane::new(a, b, c);
                for d in [d, d.with_z(d.z.next_up()), d.with_z(d.z.next_down())] {
                    assert_eq!(fast.orient3d_prepared(&pl, d), exact.orient3d(a, b, c, d), "{a} {b} {c} {d}");
                    holds(a, b, c, d, &pl);
                    cases += 1;
                }
            }
        }
        let (a, b) = (DVec3::ZERO, DVec3::X);
        let flat = PreparedPlane::new(a, b, b * 2.0);
        assert_eq!(fast.orient3d_prepared(&flat, DVec3::Y), Sign::Zero);
        let before = fast.fallbacks();
        let pl = PreparedPlane::new(DVec3::new(0.1, 0.2, 0.3), DVec3::new(1.1, 0.3, 0.2), DVec3::new(0.4, 1.5, 0.1));
        for _ in 0..1000 {
            fast.orient3d_prepared(&pl, DVec3::new(rnd(), rnd(), rnd()));
        }
        assert_eq!(fast.fallbacks(), before, "random points are settled by the filters");
        assert!(cases > 40000 && balls > 10000, "{cases} {balls}");
    }

    #[test]
    fn zero_refined_makes_exact_zeros_points_and_counts_them() {
        let undecided = Interval { lo: -1e-20, hi: 1e-20 };
        let fast = Predicates::new(Mode::Fast);
        // An exact zero becomes the point 0, which is signed (and exact in products).
        let z = fast.zero_refined(undecided, || {
            Expansion::from_f64(3.0).sub(&Expansion::from_f64(3.0)).sign() == Some(Sign::Zero)
        });
        assert_eq!(z, Interval::point(0.0));
        assert_eq!(z.sign(), Some(Sign::Zero));
        // A non-zero exact value leaves the interval undecided (the caller falls back).
        let nz = fast.zero_refined(undecided, || Expansion::from_f64(1e-30).sign() == Some(Sign::Zero));
        assert_eq!(nz, undecided);
        assert_eq!(fast.fallbacks(), 2);
        // A signed interval is returned without exact work.
        let signed = Interval { lo: 1.0, hi: 2.0 };
        assert_eq!(fast.zero_refined(signed, || unreachable!("decided")), signed);
        assert_eq!(fast.fallbacks(), 2);
        // The other modes never refine (exact mode does not evaluate intervals;
        // the unfiltered baseline takes rounded signs).
        for mode in [Mode::Exact, Mode::UnfilteredF64] {
            let p = Predicates::new(mode);
            assert_eq!(p.zero_refined(undecided, || unreachable!("{mode:?} does not refine")), undecided);
        }
    }

    /// Each lane of a batch gives bit for bit its plane's value and bound
    /// (orientation planes and general forms, at random points of several
    /// scales); unused lanes are the zero plane.
    #[test]
    fn prepared_batch_lanes_are_their_planes() {
        let mut rnd = crate::test_uniform(77);
        for i in 0..2000 {
            let scale = [1.0, 1e-3, 1e4][i % 3];
            let mut pt = || DVec3::new(rnd(), rnd(), rnd()) * scale;
            let n = 1 + i % PreparedBatch::LANES;
            let planes: Vec<PreparedPlane> = (0..n)
                .map(|j| {
                    let (a, b, c) = (pt(), pt(), pt());
                    if j % 2 == 0 {
                        PreparedPlane::new(a, b, c)
                    } else {
                        *FormFilter::new(a, [b, c], [pt(), a]).plane()
                    }
                })
                .collect();
            let batch = PreparedBatch::new(&planes);
            let d = pt();
            let (v, b) = batch.values_bounds(d);
            for (k, p) in planes.iter().enumerate() {
                let (pv, pb) = p.value_bound(d);
                assert_eq!((v[k].to_bits(), b[k].to_bits()), (pv.to_bits(), pb.to_bits()), "lane {k} of {n}");
            }
            for k in n..PreparedBatch::LANES {
                assert_eq!((v[k], b[k]), (0.0, PREPARED_ABS));
            }
        }
    }

    #[test]
    fn orient3d_convention_and_modes_agree() {
        let (a, b, c) = (DVec3::ZERO, DVec3::X, DVec3::Y);
        for mode in [Mode::Fast, Mode::Exact] {
            let p = Predicates::new(mode);
            assert_eq!(p.orient3d(a, b, c, DVec3::Z), Sign::Positive);
            assert_eq!(p.orient3d(a, b, c, -DVec3::Z), Sign::Negative);
            assert_eq!(p.orient3d(a, b, c, DVec3::new(0.3, 0.7, 0.0)), Sign::Zero);
        }
    }

    #[test]
    fn fast_mode_falls_back_on_near_degenerate_input() {
        let p = Predicates::new(Mode::Fast);
        // Points on a line with coordinates that are not exactly representable
        // sums: the filter cannot decide, the exact answer is 0.
        let a = DVec3::new(0.1, 0.2, 0.3);
        let b = DVec3::new(0.2, 0.4, 0.6);
        let c = DVec3::new(0.4, 0.8, 1.2);
        let d = DVec3::new(1.0, -1.0, 0.5);
        let s = p.orient3d(a, b, c, d);
        assert_eq!(s, Predicates::new(Mode::Exact).orient3d(a, b, c, d));
        assert!(p.fallbacks() >= 1);
    }

    /// Repeated points are zero without a fallback, where the static filter
    /// cannot tell (two equal points of the triangle: the rounded terms
    /// cancel to zero but the bound is not zero).
    #[test]
    fn repeated_points_are_zero_without_fallback() {
        let fast = Predicates::new(Mode::Fast);
        let exact = Predicates::new(Mode::Exact);
        let mut rnd = crate::test_uniform(11);
        let mut pt = || DVec3::new(rnd() * 1e3 + 0.1, rnd() * 7.0 - 3.3, rnd() * 0.01 + 5.0);
        let mut unsettled = 0;
        for _ in 0..2000 {
            let (a, c, d, e) = (pt(), pt(), pt(), pt());
            for (k, (p, q, r, s)) in [(a, a, c, d), (a, c, a, d), (c, a, a, d), (a, c, d, e)].into_iter().enumerate() {
                let (det, bound) = orient3d_bounded(p, q, r, s);
                if k < 3 && det.abs() <= bound && bound != 0.0 {
                    unsettled += 1;
                }
                assert_eq!(fast.orient3d(p, q, r, s), exact.orient3d(p, q, r, s));
            }
        }
        // The filter leaves the repeated points undecided; none of them falls
        // back (only, rarely, a generic quadruple could).
        assert!(unsettled > 1000, "{unsettled}");
        assert!(fast.fallbacks() < 10, "{}", fast.fallbacks());
    }

    #[test]
    fn generic_orient_matches_robust() {
        let pts = [
            DVec3::new(0.1, 0.2, 0.3),
            DVec3::new(1.0, 0.0, 0.5),
            DVec3::new(-0.5, 2.0, 0.25),
            DVec3::new(0.3, 0.3, 0.3),
        ];
        let e: Expansion = orient3d_in(pts[0], pts[1], pts[2], pts[3]);
        let p = Predicates::new(Mode::Exact);
        assert_eq!(e.sign().unwrap(), p.orient3d(pts[0], pts[1], pts[2], pts[3]));
    }
}
