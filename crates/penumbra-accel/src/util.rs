//! Building blocks shared by the structure crates: query polygons, the
//! conservative triangle–box test, and the top-down "splatter" split.

use glam::DVec3;
use penumbra_geom::Plane;

/// Axis-aligned bounds.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Aabb {
    /// Minimum corner.
    pub lo: DVec3,
    /// Maximum corner.
    pub hi: DVec3,
}

impl Aabb {
    /// The empty box.
    pub const EMPTY: Aabb = Aabb { lo: DVec3::splat(f64::INFINITY), hi: DVec3::splat(f64::NEG_INFINITY) };

    /// Bounds of triangles.
    pub fn of_triangles<'a>(tris: impl IntoIterator<Item = &'a [DVec3; 3]>) -> Aabb {
        let mut b = Aabb::EMPTY;
        for t in tris {
            for p in t {
                b.lo = b.lo.min(*p);
                b.hi = b.hi.max(*p);
            }
        }
        b
    }

    /// The box grown by `m` on every side.
    pub fn expanded(&self, m: f64) -> Aabb {
        Aabb { lo: self.lo - DVec3::splat(m), hi: self.hi + DVec3::splat(m) }
    }

    /// Extent of `n · x` over the box.
    #[inline]
    pub fn project(&self, n: DVec3) -> (f64, f64) {
        let c = 0.5 * (self.lo + self.hi);
        let e = 0.5 * (self.hi - self.lo);
        let m = n.dot(c);
        let r = n.abs().dot(e);
        (m - r, m + r)
    }

    /// The diagonal length.
    pub fn diagonal(&self) -> f64 {
        (self.hi - self.lo).length()
    }
}

/// A margin for floating-point classification: `1e-9` of the scene diagonal
/// (the predicates' rounding is below 1e-15 relative; the margin only makes
/// node tests conservative, it never decides an intersection).
pub fn margin(bounds: &Aabb) -> f64 {
    1e-9 * bounds.diagonal().max(1e-300)
}

/// Clips a convex planar polygon to `n · x ≤ d + eps` (Sutherland–Hodgman).
pub fn clip_polygon(poly: &[DVec3], p: &Plane, eps: f64) -> Vec<DVec3> {
    let mut out = Vec::with_capacity(poly.len() + 2);
    let n = poly.len();
    for i in 0..n {
        let (a, b) = (poly[i], poly[(i + 1) % n]);
        let (da, db) = (p.distance(a) - eps, p.distance(b) - eps);
        if da <= 0.0 {
            out.push(a);
        }
        if (da < 0.0 && db > 0.0) || (da > 0.0 && db < 0.0) {
            out.push(a + (b - a) * (da / (da - db)));
        }
    }
    out
}

/// The polygon where a plane meets a box (empty when it misses).
pub fn plane_box_polygon(plane: &Plane, b: &Aabb) -> Vec<DVec3> {
    // Start with a big square in the plane, then clip by the six box faces.
    let n = plane.n;
    let u = if n.x.abs() < 0.9 { DVec3::X.cross(n) } else { DVec3::Y.cross(n) }.normalize();
    let w = n.cross(u);
    let c = 0.5 * (b.lo + b.hi);
    let o = c - n * plane.distance(c);
    let r = b.diagonal().max(1e-300) * 2.0;
    let mut poly = vec![o + (u + w) * r, o + (-u + w) * r, o + (-u - w) * r, o + (u - w) * r];
    for (axis, lo, hi) in [(DVec3::X, b.lo.x, b.hi.x), (DVec3::Y, b.lo.y, b.hi.y), (DVec3::Z, b.lo.z, b.hi.z)] {
        poly = clip_polygon(&poly, &Plane { n: axis, d: hi }, 0.0);
        poly = clip_polygon(&poly, &Plane { n: -axis, d: -lo }, 0.0);
        if poly.is_empty() {
            break;
        }
    }
    poly
}

/// The polygons covering a wedge query inside a box: the wedge plane clipped to
/// the box and to each region (grown by `eps`).
pub fn wedge_polygons(q: &crate::WedgeQuery, b: &Aabb, eps: f64) -> Vec<Vec<DVec3>> {
    let base = plane_box_polygon(&q.plane, &b.expanded(eps));
    if base.is_empty() {
        return Vec::new();
    }
    if q.regions.is_empty() {
        return vec![base];
    }
    q.regions
        .iter()
        .map(|reg| {
            reg.iter().fold(base.clone(), |poly, p| if poly.is_empty() { poly } else { clip_polygon(&poly, p, eps) })
        })
        .filter(|p| !p.is_empty())
        .collect()
}

/// Conservative triangle–box overlap (separating axis test with margin `eps`):
/// `false` only when a separating axis with a gap larger than `eps` exists.
pub fn triangle_box_overlap(t: &[DVec3; 3], b: &Aabb, eps: f64) -> bool {
    let c = 0.5 * (b.lo + b.hi);
    let h = 0.5 * (b.hi - b.lo) + DVec3::splat(eps);
    let v = [t[0] - c, t[1] - c, t[2] - c];
    let sep = |axis: DVec3| -> bool {
        let len = axis.length();
        if len < 1e-300 {
            return false;
        }
        let p = [v[0].dot(axis), v[1].dot(axis), v[2].dot(axis)];
        let r = h.dot(axis.abs()) + eps * len;
        p[0].min(p[1]).min(p[2]) > r || p[0].max(p[1]).max(p[2]) < -r
    };
    if sep(DVec3::X) || sep(DVec3::Y) || sep(DVec3::Z) {
        return false;
    }
    let e = [v[1] - v[0], v[2] - v[1], v[0] - v[2]];
    if sep(e[0].cross(e[1])) {
        return false;
    }
    for ax in [DVec3::X, DVec3::Y, DVec3::Z] {
        for ed in e {
            if sep(ax.cross(ed)) {
                return false;
            }
        }
    }
    true
}

/// Top-down "splatter" split (Klosowski et al.): the primitives are split at the
/// mean centroid along the coordinate axis of greatest centroid variance; when
/// that leaves a side empty, at the median. Returns the split position in
/// `ids` (both halves non-empty), or `None` when all centroids coincide.
pub fn splatter_split(ids: &mut [u32], centroid: impl Fn(u32) -> DVec3) -> Option<usize> {
    let n = ids.len() as f64;
    let mean = ids.iter().map(|&i| centroid(i)).sum::<DVec3>() / n;
    let var = ids.iter().map(|&i| (centroid(i) - mean).powf(2.0)).sum::<DVec3>();
    let axis = var.max_position();
    if var[axis] == 0.0 {
        return None;
    }
    let key = |i: u32| centroid(i)[axis];
    let mut k = 0;
    for j in 0..ids.len() {
        if key(ids[j]) < mean[axis] {
            ids.swap(j, k);
            k += 1;
        }
    }
    if k == 0 || k == ids.len() {
        ids.sort_by(|&a, &b| key(a).total_cmp(&key(b)).then(a.cmp(&b)));
        k = ids.len() / 2;
    }
    Some(k)
}

/// Centroid of a triangle.
#[inline]
pub fn centroid(t: &[DVec3; 3]) -> DVec3 {
    (t[0] + t[1] + t[2]) / 3.0
}

/// Whether a set of `n · x` values over an object `[lo, hi]` can touch the wedge:
/// it straddles the plane (within `eps`) and, for some region, is not wholly
/// above one of its planes. `support(n)` returns the `(min, max)` of `n · x`.
pub fn may_touch_wedge(q: &crate::WedgeQuery, eps: f64, support: impl Fn(DVec3) -> (f64, f64)) -> bool {
    let (lo, hi) = support(q.plane.n);
    if hi < q.plane.d - eps || lo > q.plane.d + eps {
        return false;
    }
    q.regions.is_empty()
        || q.regions.iter().any(|reg| {
            reg.iter().all(|p| {
                let (lo, _) = support(p.n);
                lo <= p.d + eps
            })
        })
}

/// Whether an object can touch a convex volume: not wholly above any of its planes.
pub fn may_touch_volume(v: &crate::ConvexVolume, eps: f64, support: impl Fn(DVec3) -> (f64, f64)) -> bool {
    v.planes.iter().all(|p| support(p.n).0 <= p.d + eps)
}

/// Conservative test of one triangle against a wedge query: the triangle's
/// trace in the wedge plane (grown by `eps`) clipped to some region (grown by
/// `eps`) is non-empty. `false` only when the triangle is farther than about
/// `eps` from every region of the plane.
pub fn triangle_may_touch_wedge(t: &[DVec3; 3], q: &crate::WedgeQuery, eps: f64) -> bool {
    let d = t.map(|p| q.plane.distance(p));
    if d.iter().all(|&x| x > eps) || d.iter().all(|&x| x < -eps) {
        return false;
    }
    if q.regions.is_empty() {
        return true;
    }
    // The part of the triangle within eps of the plane.
    let mut slab = StackPoly::slab(t, d, eps);
    let last = q.regions.len() - 1;
    q.regions.iter().enumerate().any(|(i, reg)| {
        // (The slab part is convex, so its own corners can decide: all outside
        // one plane, or all inside every plane.)
        corner_decision(slab.corners(), reg, eps).unwrap_or_else(|| {
            // (The last region clips the slab itself: no copy.)
            if i == last {
                return reg.iter().all(|pl| slab.clip(pl, eps));
            }
            let mut p = slab.clone();
            reg.iter().all(|pl| p.clip(pl, eps))
        })
    })
}

/// What a triangle's corners alone decide against the convex set below
/// `planes` (grown by `eps`): `Some(false)` when all lie outside one plane,
/// `Some(true)` when all lie inside every plane, `None` otherwise.
fn corner_decision(t: &[DVec3], planes: &[Plane], eps: f64) -> Option<bool> {
    let mut all_inside = true;
    for pl in planes {
        let (mut outside, mut inside) = (true, true);
        for &p in t {
            let d = pl.distance(p) - eps;
            outside &= d > 0.0;
            inside &= d <= 0.0;
        }
        if outside {
            return Some(false);
        }
        all_inside &= inside;
    }
    all_inside.then_some(true)
}

/// A convex polygon clipped on the stack (Sutherland–Hodgman, the same
/// arithmetic as [`clip_polygon`]); past [`StackPoly::CAP`] corners it moves
/// to the heap.
#[derive(Clone)]
#[allow(clippy::large_enum_variant)] // (the point: the common case lives on the stack)
enum StackPoly {
    Stack([DVec3; StackPoly::CAP], usize),
    Heap(Vec<DVec3>),
}

impl StackPoly {
    /// Corners held on the stack: a triangle clipped by k planes has at most
    /// 3 + k corners.
    const CAP: usize = 12;

    fn of(t: &[DVec3; 3]) -> Self {
        let mut a = [DVec3::ZERO; Self::CAP];
        a[..3].copy_from_slice(t);
        StackPoly::Stack(a, 3)
    }

    /// The part of triangle `t` where `-eps ≤ d ≤ eps`, `d` being an affine
    /// function with values `d` at the corners (the triangle clipped to both
    /// sides of a slab in one walk: each edge contributes its start when inside
    /// and its crossings of the two levels, in the order met). Not empty when
    /// the corners' values do not all lie on one side of the slab.
    fn slab(t: &[DVec3; 3], d: [f64; 3], eps: f64) -> Self {
        // (Filled in place: the polygon is 296 bytes.)
        let mut poly = StackPoly::Stack([DVec3::ZERO; Self::CAP], 0);
        let StackPoly::Stack(a, m) = &mut poly else { unreachable!() };
        for i in 0..3 {
            let j = if i == 2 { 0 } else { i + 1 };
            let (p, q, dp, dq) = (t[i], t[j], d[i], d[j]);
            if -eps <= dp && dp <= eps {
                a[*m] = p;
                *m += 1;
            }
            let levels = if dp < dq { [-eps, eps] } else { [eps, -eps] };
            for l in levels {
                let (ep, eq) = (dp - l, dq - l);
                if (ep < 0.0 && eq > 0.0) || (ep > 0.0 && eq < 0.0) {
                    a[*m] = p + (q - p) * (ep / (ep - eq));
                    *m += 1;
                }
            }
        }
        poly
    }

    /// The corners left.
    fn corners(&self) -> &[DVec3] {
        match self {
            StackPoly::Stack(a, n) => &a[..*n],
            StackPoly::Heap(v) => v,
        }
    }

    /// Clips to `n · x ≤ d + eps`; `false` when nothing is left.
    fn clip(&mut self, pl: &Plane, eps: f64) -> bool {
        match self {
            StackPoly::Stack(a, n) if *n < Self::CAP => {
                let n0 = *n;
                if n0 == 0 {
                    return false;
                }
                let mut d = [0.0f64; Self::CAP];
                let (mut inside, mut outside) = (true, true);
                for i in 0..n0 {
                    d[i] = pl.distance(a[i]) - eps;
                    inside &= d[i] <= 0.0;
                    outside &= d[i] > 0.0;
                }
                // Wholly inside: unchanged; wholly outside: empty.
                if inside {
                    return true;
                }
                if outside {
                    *n = 0;
                    return false;
                }
                let mut b = [DVec3::ZERO; Self::CAP];
                let mut m = 0;
                for i in 0..n0 {
                    let j = if i + 1 == n0 { 0 } else { i + 1 };
                    let (p, q, dp, dq) = (a[i], a[j], d[i], d[j]);
                    if dp <= 0.0 {
                        b[m] = p;
                        m += 1;
                    }
                    if (dp < 0.0 && dq > 0.0) || (dp > 0.0 && dq < 0.0) {
                        b[m] = p + (q - p) * (dp / (dp - dq));
                        m += 1;
                    }
                }
                a[..m].copy_from_slice(&b[..m]);
                *n = m;
                m > 0
            }
            StackPoly::Stack(a, n) => {
                let v = clip_polygon(&a[..*n], pl, eps);
                let ok = !v.is_empty();
                *self = StackPoly::Heap(v);
                ok
            }
            StackPoly::Heap(v) => {
                *v = clip_polygon(v, pl, eps);
                !v.is_empty()
            }
        }
    }
}

/// Whether a triangle lies strictly outside one of the planes (so outside
/// the convex volume they bound): the cheap screen that needs no clip.
pub fn triangle_outside_planes(tri: &[DVec3; 3], planes: &[Plane]) -> bool {
    planes.iter().any(|p| tri.iter().all(|&x| p.distance(x) > 0.0))
}

/// Conservative test of one triangle against a convex volume.
pub fn triangle_may_touch_volume(t: &[DVec3; 3], v: &crate::ConvexVolume, eps: f64) -> bool {
    corner_decision(t, &v.planes, eps).unwrap_or_else(|| {
        let mut p = StackPoly::of(t);
        v.planes.iter().all(|pl| p.clip(pl, eps))
    })
}

/// A node of a flat binary BVH: `count == 0` is an inner node with children at
/// `first` and `first + 1`; otherwise a leaf over `prims[first .. first + count]`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct BvhNode {
    /// First child, or first primitive of a leaf.
    pub first: u32,
    /// Primitive count of a leaf; 0 for an inner node.
    pub count: u32,
}
const _: () = assert!(std::mem::size_of::<BvhNode>() == 8);

/// Depth-first traversal of a flat BVH: nodes for which `keep(node)` is false
/// are pruned with their subtrees; leaves that are kept emit their primitives.
pub fn traverse_bvh(
    nodes: &[BvhNode],
    prims: &[u32],
    keep: impl Fn(usize) -> bool,
    scratch: &mut crate::Scratch,
    out: &mut Vec<u32>,
    stats: &mut crate::QueryStats,
) {
    if nodes.is_empty() {
        return;
    }
    // Each node is tested when it is reached (one call site of `keep`, which
    // the compiler then inlines); a kept inner node stacks its right child
    // and goes on with its left, so the traversal is depth-first, left to
    // right. (The stack and the counters are locals during the loop, so they
    // live in registers rather than being written back through `scratch` and
    // `stats` at every node.)
    let mut stack = std::mem::take(&mut scratch.stack);
    stack.clear();
    let (mut visited, mut returned) = (0u64, 0u64);
    let mut n = 0u32;
    loop {
        visited += 1;
        if keep(n as usize) {
            let node = nodes[n as usize];
            if node.count == 0 {
                stack.push(node.first + 1);
                n = node.first;
                continue;
            }
            let ps = &prims[node.first as usize..(node.first + node.count) as usize];
            // (One primitive, the usual leaf: a push, not a copy call.)
            if let [p] = ps {
                out.push(*p);
            } else {
                out.extend_from_slice(ps);
            }
            returned += ps.len() as u64;
        }
        match stack.pop() {
            Some(m) => n = m,
            None => break,
        }
    }
    stats.nodes_visited += visited;
    stats.faces_returned += returned;
    scratch.stack = stack;
}

#[cfg(test)]
mod tests {
    use super::*;

    use penumbra_geom::testing::uniform;

    /// The corners of a [`StackPoly`] (empty when clipped away).
    fn corners(p: &StackPoly) -> Vec<DVec3> {
        p.corners().to_vec()
    }

    /// The clip on the stack is [`clip_polygon`] bit for bit, past
    /// the stack's capacity too (a triangle through up to 20 random planes,
    /// some through its corners, some with a margin).
    #[test]
    fn stack_clip_is_the_general_clip() {
        let mut rnd = uniform(0x2545_f491_4f6c_dd1du64);
        let mut clipped = 0;
        for case in 0..4000 {
            let t = [0, 1, 2].map(|_| DVec3::new(rnd(), rnd(), rnd()));
            let (mut stack, mut general) = (StackPoly::of(&t), t.to_vec());
            for k in 0..(case % 21) {
                let n = DVec3::new(rnd(), rnd(), rnd());
                let d = if k % 3 == 0 { n.dot(t[k % 3]) } else { 0.3 * rnd() };
                let (pl, eps) = (Plane { n, d }, if k % 4 == 0 { 1e-3 } else { 0.0 });
                let ok = stack.clip(&pl, eps);
                general = clip_polygon(&general, &pl, eps);
                assert_eq!(ok, !general.is_empty(), "case {case}, plane {k}");
                assert_eq!(corners(&stack), general, "case {case}, plane {k}");
                if general.is_empty() {
                    break;
                }
                clipped += 1;
            }
        }
        assert!(clipped > 4000, "{clipped}");
    }

    /// The one-walk slab part is the triangle clipped to both sides of the
    /// slab in turn: the same corners in the same cyclic order (up to
    /// rounding: crossings are taken on the original edges), including
    /// corners on a level and slabs wider than the triangle.
    #[test]
    fn slab_part_is_the_two_clips() {
        let mut rnd = uniform(0x9e37_79b9_7f4a_7c15u64);
        let mut shapes = std::collections::BTreeSet::new();
        for case in 0..4000 {
            let t = [0, 1, 2].map(|_| DVec3::new(rnd(), rnd(), rnd()));
            let n = DVec3::new(rnd(), rnd(), rnd()).normalize();
            let eps = [1e-3, 0.05, 0.3, 2.0][case % 4];
            // Some planes through a corner, some a level's width from one.
            let d = match case % 5 {
                0 => n.dot(t[0]),
                1 => n.dot(t[1]) + eps,
                _ => 0.5 * rnd(),
            };
            let pl = Plane { n, d };
            let vals = t.map(|p| pl.distance(p));
            if vals.iter().all(|&x| x > eps) || vals.iter().all(|&x| x < -eps) {
                continue;
            }
            let below = Plane { n: -n, d: -d };
            let mut two = StackPoly::of(&t);
            let kept = two.clip(&pl, eps) && two.clip(&below, eps);
            let one = StackPoly::slab(&t, vals, eps);
            let (a, b) = (corners(&one), corners(&two));
            assert_eq!(!a.is_empty(), kept, "case {case}");
            assert_eq!(a.len(), b.len(), "case {case}: {a:?} vs {b:?}");
            for (x, y) in a.iter().zip(&b) {
                assert!(x.distance(*y) < 1e-12, "case {case}: {a:?} vs {b:?}");
            }
            shapes.insert(a.len());
        }
        // Triangles wholly inside, cut on one side, on both sides, through corners.
        assert!(shapes.len() >= 4, "{shapes:?}");
    }
}
