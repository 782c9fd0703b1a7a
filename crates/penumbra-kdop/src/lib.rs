//! # penumbra-kdop
//!
//! A bounding volume hierarchy of k-DOPs (discrete orientation polytopes) for
//! k = 6 (axis-aligned boxes), 14, 18 and 26, built top-down with the
//! "splatter" strategy (split perpendicular to the coordinate axis of greatest
//! centroid variance), answering the [`Accelerator`] queries of `penumbra-accel`.
//!
//! Depends on `penumbra-geom` and `penumbra-accel` only.
//!
//! # Plane classification
//! * [`PlaneTest::Exact`]: the exact extent of `n · x` over the k-DOP. By LP
//!   duality, `max { n·x : lo ≤ a_i·x ≤ hi }` is the minimum, over triples of
//!   independent DOP axes, of `Σ λ_t (λ_t ≥ 0 ? hi_t : lo_t)` with
//!   `n = Σ λ_t a_t`; the λ depend only on `n`, so they are computed once per
//!   query plane and are valid for every node (the "per-direction data" of the
//!   extremal-vertex method). For k = 6 this is the box projection.
//! * [`PlaneTest::Wrap`] (the paper's test for 18 and 26): the query region is
//!   wrapped in a k-DOP and the node is kept when all k/2 intervals overlap.
//!
//! # Example
//! ```
//! use glam::DVec3;
//! use penumbra_accel::{Accelerator, QueryStats, Scratch, WedgeQuery};
//! use penumbra_geom::Plane;
//! use penumbra_kdop::{KdopBvh, KdopParams};
//! let tris = vec![
//!     [DVec3::new(0.0, 0.0, 0.0), DVec3::new(1.0, 0.0, 0.0), DVec3::new(0.0, 1.0, 0.0)],
//!     [DVec3::new(5.0, 5.0, 5.0), DVec3::new(6.0, 5.0, 5.0), DVec3::new(5.0, 6.0, 5.0)],
//! ];
//! let bvh = KdopBvh::build(&tris, KdopParams { k: 14, ..KdopParams::default() });
//! bvh.validate(&tris).unwrap();
//! // The plane z = 0.5 below the plane x = 2 (a half-plane region).
//! let q = WedgeQuery {
//!     plane: Plane { n: DVec3::Z, d: 0.0 },
//!     regions: vec![vec![Plane { n: DVec3::X, d: 2.0 }]],
//! };
//! let (mut out, mut s, mut st) = (Vec::new(), Scratch::default(), QueryStats::default());
//! bvh.query_wedge(&q, &mut s, &mut out, &mut st);
//! assert_eq!(out, vec![0]);
//! ```

use glam::DVec3;
use penumbra_accel::util::{self, Aabb, BvhNode as Node};
use penumbra_accel::{Accelerator, ConvexVolume, InvalidStructure, QueryStats, Scratch, WedgeQuery, check_count};
use penumbra_geom::Plane;

/// How a node is classified against a query plane.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum PlaneTest {
    /// Exact extent of the k-DOP along the plane normal.
    #[default]
    Exact,
    /// Wrap the query in a k-DOP and test k/2 interval overlaps (conservative).
    Wrap,
}

/// Build and query parameters.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct KdopParams {
    /// 6, 14, 18 or 26.
    pub k: usize,
    /// Maximum primitives per leaf.
    pub leaf_size: usize,
    /// Plane classification.
    pub test: PlaneTest,
}

impl Default for KdopParams {
    fn default() -> Self {
        KdopParams { k: 6, leaf_size: 1, test: PlaneTest::Exact }
    }
}

/// The spelling of `kdop:…`: `k=6,leaf=1,test=exact`.
impl std::fmt::Display for KdopParams {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let t = match self.test {
            PlaneTest::Exact => "exact",
            PlaneTest::Wrap => "wrap",
        };
        write!(f, "k={},leaf={},test={t}", self.k, self.leaf_size)
    }
}

/// Parses `k=…,leaf=…,test=exact|wrap` (any subset, the rest default) and
/// validates it.
impl std::str::FromStr for KdopParams {
    type Err = penumbra_accel::ParamError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        use penumbra_accel::{ParamError, parse_choice, parse_value};
        let p = penumbra_accel::parse_params(s, |p: &mut KdopParams, k, v| {
            match k {
                "k" => p.k = parse_value(k, v)?,
                "leaf" => p.leaf_size = parse_value(k, v)?,
                "test" => {
                    let choices = [("exact", PlaneTest::Exact), ("wrap", PlaneTest::Wrap)];
                    p.test = parse_choice("test", v, &choices, "exact or wrap")?;
                }
                _ => return Err(ParamError::Unknown(k.into())),
            }
            Ok(())
        })?;
        p.validate()?;
        Ok(p)
    }
}

impl KdopParams {
    /// Checks every parameter's range.
    pub fn validate(&self) -> Result<(), penumbra_accel::ParamError> {
        if ![6, 14, 18, 26].contains(&self.k) {
            return Err(penumbra_accel::ParamError::Range {
                param: "k",
                expected: "6, 14, 18 or 26",
                value: self.k.to_string(),
            });
        }
        Ok(())
    }
}

/// The axes of a k-DOP (k/2 directions, not normalised).
pub fn axes(k: usize) -> Vec<DVec3> {
    let mut a = vec![DVec3::X, DVec3::Y, DVec3::Z];
    let corners =
        [DVec3::new(1.0, 1.0, 1.0), DVec3::new(1.0, 1.0, -1.0), DVec3::new(1.0, -1.0, 1.0), DVec3::new(-1.0, 1.0, 1.0)];
    let edges = [
        DVec3::new(1.0, 1.0, 0.0),
        DVec3::new(1.0, -1.0, 0.0),
        DVec3::new(1.0, 0.0, 1.0),
        DVec3::new(1.0, 0.0, -1.0),
        DVec3::new(0.0, 1.0, 1.0),
        DVec3::new(0.0, 1.0, -1.0),
    ];
    match k {
        6 => {}
        14 => a.extend(corners),
        18 => a.extend(edges),
        26 => {
            a.extend(corners);
            a.extend(edges);
        }
        _ => panic!("k must be 6, 14, 18 or 26, got {k}"),
    }
    a
}

/// Per-query data of the exact test: for each independent triple of axes, the
/// coordinates λ of a plane normal in that basis.
struct Dual {
    /// The plane normal itself.
    n: DVec3,
    terms: Vec<([usize; 3], [f64; 3])>,
}

/// Planes `n · x ≤ d` for box (k = 6) tests, four to a block (structure of
/// arrays, so the four sums of a block are one vector computation): per axis
/// the least of `n · low` and `n · high` is the product `reaches_below`
/// picks (`n ≥ 0`: the low bound; `n < 0`: the high bound; NaN: NaN), added
/// in the same order, so the same answers.
struct BoxPlanes {
    blocks: Vec<PlaneBlock>,
}

/// Four planes of [`BoxPlanes`]: normals per axis, thresholds.
#[derive(Clone, Copy)]
struct PlaneBlock {
    n: [[f64; 4]; 3],
    d: [f64; 4],
}

impl BoxPlanes {
    /// The planes, thresholds grown by `eps`; a last block short of four is
    /// filled with copies of its first plane (the same answer again).
    fn new(planes: &[Plane], eps: f64) -> Self {
        let blocks = planes
            .chunks(4)
            .map(|c| {
                let p = |j: usize| c.get(j).unwrap_or(&c[0]);
                PlaneBlock {
                    n: [0, 1, 2].map(|k| [0, 1, 2, 3].map(|j| p(j).n[k])),
                    d: [0, 1, 2, 3].map(|j| p(j).d + eps),
                }
            })
            .collect();
        BoxPlanes { blocks }
    }

    /// Whether box `b` (per axis `[low, high]`) may reach below every plane.
    #[inline]
    fn reach_below(&self, b: &[[f64; 2]; 3]) -> bool {
        self.blocks.iter().all(|blk| {
            let term = |k: usize, j: usize| {
                let (lo, hi) = (blk.n[k][j] * b[k][0], blk.n[k][j] * b[k][1]);
                if hi < lo { hi } else { lo }
            };
            // (As integers: `&` of four booleans compiles to one vector test.)
            let within = |j: usize| u8::from(term(0, j) + term(1, j) + term(2, j) <= blk.d[j]);
            (within(0) & within(1) & within(2) & within(3)) == 1
        })
    }
}

/// The BVH.
#[derive(Clone, Debug)]
pub struct KdopBvh {
    params: KdopParams,
    axes: Vec<DVec3>,
    /// Independent triples of axes and the inverse of their matrix (rows).
    triples: Vec<([usize; 3], [DVec3; 3])>,
    nodes: Vec<Node>,
    /// Per node, `k/2` intervals `[lo, hi]` along `axes`.
    bounds: Vec<[f64; 2]>,
    /// Per node, `k` witnesses: the triangle vertices attaining each bound
    /// (points of the k-DOP, so `n · p` bounds its extent from inside).
    witness: Vec<DVec3>,
    prims: Vec<u32>,
    nfaces: usize,
    scene: Aabb,
    eps: f64,
}

impl KdopBvh {
    /// [`KdopBvh::build`], or the parameter that is out of range.
    pub fn try_build(tris: &[[DVec3; 3]], params: KdopParams) -> Result<KdopBvh, penumbra_accel::ParamError> {
        params.validate()?;
        Ok(KdopBvh::build(tris, params))
    }

    /// Builds the hierarchy over a triangle list.
    ///
    /// Panics when `params` fails [`KdopParams::validate`]; [`KdopBvh::try_build`]
    /// returns the error instead.
    pub fn build(tris: &[[DVec3; 3]], params: KdopParams) -> KdopBvh {
        if let Err(e) = params.validate() {
            panic!("{e}");
        }
        let ax = axes(params.k);
        let m = ax.len();
        let mut triples = Vec::new();
        for i in 0..m {
            for j in i + 1..m {
                for k in j + 1..m {
                    let (a, b, c) = (ax[i], ax[j], ax[k]);
                    let det = a.dot(b.cross(c));
                    if det.abs() > 1e-12 {
                        // Rows of the inverse of the matrix with columns a, b, c.
                        let inv = [b.cross(c) / det, c.cross(a) / det, a.cross(b) / det];
                        triples.push(([i, j, k], inv));
                    }
                }
            }
        }
        let scene = Aabb::of_triangles(tris);
        let mut bvh = KdopBvh {
            params: KdopParams { leaf_size: params.leaf_size.max(1), ..params },
            axes: ax,
            triples,
            nodes: Vec::new(),
            bounds: Vec::new(),
            witness: Vec::new(),
            prims: (0..tris.len() as u32).collect(),
            nfaces: tris.len(),
            scene,
            eps: util::margin(&scene),
        };
        if tris.is_empty() {
            return bvh;
        }
        bvh.nodes.push(Node { first: 0, count: 0 });
        bvh.bounds.extend(std::iter::repeat_n([0.0; 2], m));
        // (k = 6 needs no witnesses: its box test is exact and cheap.)
        let wit = if params.k > 6 { 2 * m } else { 0 };
        bvh.witness.extend(std::iter::repeat_n(DVec3::ZERO, wit));
        let mut stack = vec![(0usize, 0usize, tris.len())];
        let mut prims = std::mem::take(&mut bvh.prims);
        while let Some((node, lo, hi)) = stack.pop() {
            let ids = &mut prims[lo..hi];
            for (a, axis) in bvh.axes.iter().enumerate() {
                let (mut mn, mut mx) = (f64::INFINITY, f64::NEG_INFINITY);
                let (mut pmn, mut pmx) = (DVec3::ZERO, DVec3::ZERO);
                for &f in ids.iter() {
                    for p in &tris[f as usize] {
                        let v = axis.dot(*p);
                        if v < mn {
                            mn = v;
                            pmn = *p;
                        }
                        if v > mx {
                            mx = v;
                            pmx = *p;
                        }
                    }
                }
                bvh.bounds[node * m + a] = [mn, mx];
                if wit > 0 {
                    bvh.witness[2 * (node * m + a)] = pmn;
                    bvh.witness[2 * (node * m + a) + 1] = pmx;
                }
            }
            let split = if ids.len() > bvh.params.leaf_size {
                util::splatter_split(ids, |f| util::centroid(&tris[f as usize]))
            } else {
                None
            };
            match split {
                None => bvh.nodes[node] = Node { first: lo as u32, count: (hi - lo) as u32 },
                Some(s) => {
                    let c = bvh.nodes.len();
                    bvh.nodes[node] = Node { first: c as u32, count: 0 };
                    bvh.nodes.push(Node { first: 0, count: 0 });
                    bvh.nodes.push(Node { first: 0, count: 0 });
                    bvh.bounds.extend(std::iter::repeat_n([0.0; 2], 2 * m));
                    bvh.witness.extend(std::iter::repeat_n(DVec3::ZERO, 2 * wit));
                    stack.push((c + 1, lo + s, hi));
                    stack.push((c, lo, lo + s));
                }
            }
        }
        bvh.prims = prims;
        bvh
    }

    /// The parameters.
    pub fn params(&self) -> KdopParams {
        self.params
    }

    /// Node count.
    pub fn node_count(&self) -> usize {
        self.nodes.len()
    }

    fn node_bounds(&self, n: usize) -> &[[f64; 2]] {
        let m = self.axes.len();
        &self.bounds[n * m..(n + 1) * m]
    }

    fn dual(&self, n: DVec3) -> Dual {
        if self.params.k == 6 {
            return Dual { n, terms: vec![([0, 1, 2], [n.x, n.y, n.z])] };
        }
        Dual {
            n,
            terms: self.triples.iter().map(|(ix, inv)| (*ix, [inv[0].dot(n), inv[1].dot(n), inv[2].dot(n)])).collect(),
        }
    }

    /// Exact `(min, max)` of `n · x` over node `node`'s k-DOP, given `dual(n)`
    /// (the reference the unit tests check `reaches_below`/`above` against).
    #[cfg(test)]
    #[inline]
    fn extent(&self, node: usize, d: &Dual) -> (f64, f64) {
        let b = self.node_bounds(node);
        let (mut hi, mut lo) = (f64::INFINITY, f64::NEG_INFINITY);
        for (ix, lam) in &d.terms {
            let (mut up, mut dn) = (0.0, 0.0);
            for t in 0..3 {
                let [l, h] = b[ix[t]];
                let x = lam[t];
                if x >= 0.0 {
                    up += x * h;
                    dn += x * l;
                } else {
                    up += x * l;
                    dn += x * h;
                }
            }
            hi = f64::min(hi, up);
            lo = f64::max(lo, dn);
        }
        (lo, hi)
    }

    /// Whether the smallest `n · x` over node `node`'s k-DOP is at most `thr`
    /// (`n` and `dual(n)` in `d`): the box (which contains the k-DOP) rejects
    /// cheaply, a witness vertex accepts cheaply, the exact dual bound decides
    /// the rest. Same answer as `extent(node, d).0 <= thr` up to rounding.
    #[inline]
    fn reaches_below(&self, node: usize, d: &Dual, thr: f64) -> bool {
        let b = self.node_bounds(node);
        let n = d.n;
        let pick = |x: f64, [l, h]: [f64; 2]| if x >= 0.0 { x * l } else { x * h };
        // (For k = 6 the box is the k-DOP: this sum is `extent(node, d).0`,
        // the same products added in the same order.)
        let lo = pick(n.x, b[0]) + pick(n.y, b[1]) + pick(n.z, b[2]);
        if self.params.k == 6 || lo > thr {
            return lo <= thr;
        }
        let m = self.axes.len();
        if self.witness[2 * node * m..2 * (node + 1) * m].iter().any(|p| n.dot(*p) <= thr) {
            return true;
        }
        d.terms.iter().all(|(ix, lam)| (0..3).map(|t| pick(lam[t], b[ix[t]])).sum::<f64>() <= thr)
    }

    /// Whether the largest `n · x` over node `node`'s k-DOP is at least `thr`
    /// (as [`KdopBvh::reaches_below`], mirrored).
    #[inline]
    fn reaches_above(&self, node: usize, d: &Dual, thr: f64) -> bool {
        let b = self.node_bounds(node);
        let n = d.n;
        let pick = |x: f64, [l, h]: [f64; 2]| if x >= 0.0 { x * h } else { x * l };
        let hi = pick(n.x, b[0]) + pick(n.y, b[1]) + pick(n.z, b[2]);
        if self.params.k == 6 || hi < thr {
            return hi >= thr;
        }
        let m = self.axes.len();
        if self.witness[2 * node * m..2 * (node + 1) * m].iter().any(|p| n.dot(*p) >= thr) {
            return true;
        }
        d.terms.iter().all(|(ix, lam)| (0..3).map(|t| pick(lam[t], b[ix[t]])).sum::<f64>() >= thr)
    }

    /// The invariants of [`Accelerator::validate`]: every face is in exactly
    /// one leaf, every node's k-DOP contains its faces and its children's
    /// k-DOPs, all nodes reachable.
    fn invariants(&self, tris: &[[DVec3; 3]]) -> Result<(), String> {
        if self.nfaces == 0 {
            return if self.nodes.is_empty() { Ok(()) } else { Err("nodes without faces".into()) };
        }
        let mut seen = vec![0u32; self.nfaces];
        let mut reached = vec![false; self.nodes.len()];
        let mut stack = vec![0usize];
        let tol = self.eps;
        while let Some(n) = stack.pop() {
            if reached[n] {
                return Err(format!("node {n} reached twice"));
            }
            reached[n] = true;
            let node = self.nodes[n];
            let b = self.node_bounds(n);
            if !self.witness.is_empty() {
                let m = self.axes.len();
                for (w, p) in self.witness[2 * n * m..2 * (n + 1) * m].iter().enumerate() {
                    let a = w / 2;
                    let v = self.axes[a].dot(*p);
                    if (v - b[a][w % 2]).abs() > tol
                        || self.axes.iter().zip(b).any(|(ax, iv)| ax.dot(*p) < iv[0] - tol || ax.dot(*p) > iv[1] + tol)
                    {
                        return Err(format!("node {n}: witness {w} does not attain its bound inside the k-DOP"));
                    }
                }
            }
            if node.count == 0 {
                for c in [node.first as usize, node.first as usize + 1] {
                    if c >= self.nodes.len() {
                        return Err(format!("node {n}: child {c} out of range"));
                    }
                    for (a, iv) in self.node_bounds(c).iter().enumerate() {
                        if iv[0] < b[a][0] - tol || iv[1] > b[a][1] + tol {
                            return Err(format!("node {n}: child {c} not contained along axis {a}"));
                        }
                    }
                    stack.push(c);
                }
            } else {
                for &f in &self.prims[node.first as usize..(node.first + node.count) as usize] {
                    seen[f as usize] += 1;
                    for p in &tris[f as usize] {
                        for (a, axis) in self.axes.iter().enumerate() {
                            let v = axis.dot(*p);
                            if v < b[a][0] - tol || v > b[a][1] + tol {
                                return Err(format!("leaf {n}: face {f} outside along axis {a}"));
                            }
                        }
                    }
                }
            }
        }
        if let Some(n) = reached.iter().position(|r| !r) {
            return Err(format!("node {n} unreachable"));
        }
        if let Some(f) = seen.iter().position(|&c| c != 1) {
            return Err(format!("face {f} is in {} leaves", seen[f]));
        }
        Ok(())
    }

    fn traverse(
        &self,
        keep: impl Fn(usize) -> bool,
        scratch: &mut Scratch,
        out: &mut Vec<u32>,
        stats: &mut QueryStats,
    ) {
        util::traverse_bvh(&self.nodes, &self.prims, keep, scratch, out, stats);
    }

    /// The k-DOP intervals of a set of points.
    fn wrap(&self, pts: &[DVec3]) -> Vec<[f64; 2]> {
        self.axes
            .iter()
            .map(|a| {
                pts.iter().fold([f64::INFINITY, f64::NEG_INFINITY], |[l, h], p| {
                    let v = a.dot(*p);
                    [l.min(v), h.max(v)]
                })
            })
            .collect()
    }

    fn overlaps(&self, node: usize, w: &[[f64; 2]]) -> bool {
        let e = self.eps;
        self.node_bounds(node).iter().zip(w).all(|(b, q)| b[0] <= q[1] + e && q[0] <= b[1] + e)
    }
}

impl Accelerator for KdopBvh {
    fn validate(&self, tris: &[[DVec3; 3]]) -> Result<(), InvalidStructure> {
        check_count(self, tris)?;
        self.invariants(tris).map_err(|detail| InvalidStructure { structure: self.name(), detail })
    }
    fn faces(&self) -> usize {
        self.nfaces
    }
    fn name(&self) -> &'static str {
        "kdop"
    }
    fn params(&self) -> String {
        self.params.to_string()
    }
    fn memory_bytes(&self) -> usize {
        std::mem::size_of::<Self>()
            + self.nodes.len() * std::mem::size_of::<Node>()
            + self.bounds.len() * std::mem::size_of::<[f64; 2]>()
            + self.witness.len() * std::mem::size_of::<DVec3>()
            + self.prims.len() * 4
            + self.axes.len() * 24
            + self.triples.len() * std::mem::size_of::<([usize; 3], [DVec3; 3])>()
    }
    fn query_wedge(&self, q: &WedgeQuery, scratch: &mut Scratch, out: &mut Vec<u32>, stats: &mut QueryStats) {
        let eps = self.eps;
        match self.params.test {
            PlaneTest::Exact if self.params.k == 6 => {
                let (boxes, _) = self.bounds.as_chunks::<3>();
                // The slab around the plane as two planes — `n · x ≤ d + eps`
                // and `−n · x ≤ −d + eps` (the least `−n · x` over a box is
                // minus the largest `n · x`, exactly) — in front of each
                // region's planes: a node is kept when some region's blocks
                // all reach below (the slab ∧ some region, the slab alone
                // without regions).
                let slab = [q.plane, Plane { n: -q.plane.n, d: -q.plane.d }];
                let with_slab = |r: &[Plane]| BoxPlanes::new(&[&slab[..], r].concat(), eps);
                let regions: Vec<BoxPlanes> = if q.regions.is_empty() {
                    vec![with_slab(&[])]
                } else {
                    q.regions.iter().map(|r| with_slab(r)).collect()
                };
                let keep = |n: usize| regions.iter().any(|r| r.reach_below(&boxes[n]));
                self.traverse(keep, scratch, out, stats);
            }
            PlaneTest::Exact => {
                let dw = self.dual(q.plane.n);
                let dr: Vec<Vec<(Dual, f64)>> =
                    q.regions.iter().map(|r| r.iter().map(|p| (self.dual(p.n), p.d)).collect()).collect();
                self.traverse(
                    |n| {
                        if !self.reaches_above(n, &dw, q.plane.d - eps) || !self.reaches_below(n, &dw, q.plane.d + eps)
                        {
                            return false;
                        }
                        dr.is_empty()
                            || dr.iter().any(|reg| reg.iter().all(|(d, off)| self.reaches_below(n, d, off + eps)))
                    },
                    scratch,
                    out,
                    stats,
                );
            }
            PlaneTest::Wrap => {
                let polys = util::wedge_polygons(q, &self.scene, eps);
                let wraps: Vec<Vec<[f64; 2]>> = polys.iter().map(|p| self.wrap(p)).collect();
                self.traverse(|n| wraps.iter().any(|w| self.overlaps(n, w)), scratch, out, stats);
            }
        }
    }
    fn query_volume(&self, v: &ConvexVolume, scratch: &mut Scratch, out: &mut Vec<u32>, stats: &mut QueryStats) {
        let eps = self.eps;
        if self.params.k == 6 {
            let (boxes, _) = self.bounds.as_chunks::<3>();
            let planes = BoxPlanes::new(&v.planes, eps);
            let keep = |node: usize| planes.reach_below(&boxes[node]);
            self.traverse(keep, scratch, out, stats);
            return;
        }
        let duals: Vec<(Dual, f64)> = v.planes.iter().map(|p| (self.dual(p.n), p.d)).collect();
        self.traverse(|n| duals.iter().all(|(d, off)| self.reaches_below(n, d, off + eps)), scratch, out, stats);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    proptest::proptest! {
        /// The four-plane blocks give the general test's answer, for any
        /// number of planes (short last blocks), zero and negative normal
        /// components, and boxes that touch a plane exactly.
        #[test]
        fn plane_blocks_agree_with_single_planes(
            planes in proptest::collection::vec(
                (proptest::array::uniform3(-2i32..=2), -4i32..=4), 0..10),
            lo in proptest::array::uniform3(-3i32..=3),
            ext in proptest::array::uniform3(0i32..=3),
        ) {
            let planes: Vec<Plane> = planes
                .iter()
                .map(|(n, d)| Plane {
                    n: DVec3::new(n[0] as f64, n[1] as f64, n[2] as f64) * 0.5,
                    d: *d as f64 * 0.25,
                })
                .collect();
            // The box as the root of a one-face k = 6 hierarchy, whose general
            // plane test (`reaches_below` / `reaches_above`) is the reference.
            let corner = |k: i32| [0, 1, 2].map(|a| (lo[a] + k * ext[a]) as f64 * 0.5);
            let [l, h] = [0, 1].map(|k| DVec3::from(corner(k)));
            let bvh = KdopBvh::build(&[[l, h, h]], KdopParams { k: 6, ..KdopParams::default() });
            let (boxes, _) = bvh.bounds.as_chunks::<3>();
            let b = boxes[0];
            proptest::prop_assert_eq!(b, [0, 1, 2].map(|a| [l[a], h[a]]));
            for eps in [0.0, 1e-9] {
                let single = planes.iter().all(|p| bvh.reaches_below(0, &bvh.dual(p.n), p.d + eps));
                proptest::prop_assert_eq!(BoxPlanes::new(&planes, eps).reach_below(&b), single);
                // A plane negated is the other side of the slab: the least
                // `−n · x` is minus the largest `n · x`, exactly.
                for p in &planes {
                    let above = bvh.reaches_above(0, &bvh.dual(p.n), p.d - eps);
                    let negated = [Plane { n: -p.n, d: -p.d }];
                    proptest::prop_assert_eq!(BoxPlanes::new(&negated, eps).reach_below(&b), above);
                }
            }
        }
    }

    #[test]
    fn exact_extent_of_a_14dop_is_tight() {
        // A single point: every k-DOP degenerates to it, and the exact extent
        // along any direction is the projection of the point.
        let p = DVec3::new(0.3, -1.2, 2.5);
        let tris = vec![[p, p, p]];
        for k in [6, 14, 18, 26] {
            let b = KdopBvh::build(&tris, KdopParams { k, ..KdopParams::default() });
            let n = DVec3::new(0.36, -0.48, 0.8);
            let (lo, hi) = b.extent(0, &b.dual(n));
            assert!((lo - n.dot(p)).abs() < 1e-12 && (hi - n.dot(p)).abs() < 1e-12, "k={k}: {lo} {hi}");
        }
        // A unit cube's 14-DOP cuts its corners: along (1,1,1)/√3 the extent is
        // the corner slab, not the box corner.
        let c = [DVec3::ZERO, DVec3::X, DVec3::Y, DVec3::Z];
        let tris = vec![[c[0], c[1], c[2]], [c[0], c[1], c[3]], [c[1], c[2], c[3]]];
        let b = KdopBvh::build(&tris, KdopParams { k: 14, leaf_size: 8, ..KdopParams::default() });
        let n = DVec3::ONE.normalize();
        let (_, hi) = b.extent(0, &b.dual(n));
        assert!((hi - 1.0 / 3f64.sqrt()).abs() < 1e-12, "{hi}");
        let b6 = KdopBvh::build(&tris, KdopParams { k: 6, leaf_size: 8, ..KdopParams::default() });
        let (_, hi6) = b6.extent(0, &b6.dual(n));
        assert!((hi6 - 3.0 / 3f64.sqrt()).abs() < 1e-12, "{hi6}");
    }
}
