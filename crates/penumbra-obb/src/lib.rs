//! # penumbra-obb
//!
//! An OBB tree: every node is an oriented bounding box whose axes are the
//! eigenvectors of the area-weighted covariance of the node's triangles
//! (nalgebra's symmetric eigen-solver), expressed in the global frame since the
//! scene is static. Built top-down, splitting at the mean centroid along the
//! box's longest axis. A plane `n · x = d` is classified with the radius
//! `r = Σ eᵢ |n · uᵢ|` about the centre.
//!
//! Depends on `penumbra-geom`, `penumbra-accel` and `nalgebra` only.
//!
//! # Example
//! ```
//! use glam::DVec3;
//! use penumbra_accel::{Accelerator, QueryStats, Scratch, WedgeQuery};
//! use penumbra_geom::Plane;
//! use penumbra_obb::{ObbParams, ObbTree};
//! let tris = vec![
//!     [DVec3::new(0.0, 0.0, 0.0), DVec3::new(1.0, 0.0, 0.0), DVec3::new(0.0, 1.0, 0.0)],
//!     [DVec3::new(5.0, 5.0, 5.0), DVec3::new(6.0, 5.0, 5.0), DVec3::new(5.0, 6.0, 5.0)],
//! ];
//! let tree = ObbTree::build(&tris, ObbParams::default());
//! tree.validate(&tris).unwrap();
//! let q = WedgeQuery { plane: Plane { n: DVec3::Z, d: 5.0 }, regions: vec![] };
//! let (mut out, mut s, mut st) = (Vec::new(), Scratch::default(), QueryStats::default());
//! tree.query_wedge(&q, &mut s, &mut out, &mut st);
//! assert_eq!(out, vec![1]);
//! ```

use glam::DVec3;
use penumbra_accel::util::{self, Aabb, BvhNode as Node};
use penumbra_accel::{Accelerator, ConvexVolume, InvalidStructure, QueryStats, Scratch, WedgeQuery, check_count};

/// An oriented box: centre, orthonormal axes, half-extents.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Obb {
    /// Centre.
    pub center: DVec3,
    /// Orthonormal axes.
    pub axes: [DVec3; 3],
    /// Half-extents along the axes.
    pub half: DVec3,
}

impl Obb {
    /// `(min, max)` of `n · x` over the box.
    #[inline]
    pub fn project(&self, n: DVec3) -> (f64, f64) {
        let m = n.dot(self.center);
        let r = self.half.x * n.dot(self.axes[0]).abs()
            + self.half.y * n.dot(self.axes[1]).abs()
            + self.half.z * n.dot(self.axes[2]).abs();
        (m - r, m + r)
    }

    /// The box fitted to triangles: axes from their area-weighted covariance.
    pub fn fit(tris: &[[DVec3; 3]], ids: &[u32]) -> Obb {
        // Covariance of the triangles as area-weighted uniform distributions.
        let (mut area, mut mean) = (0.0, DVec3::ZERO);
        let mut pts_mean = DVec3::ZERO;
        for &f in ids {
            let t = &tris[f as usize];
            let a = 0.5 * (t[1] - t[0]).cross(t[2] - t[0]).length();
            area += a;
            mean += a * util::centroid(t);
            pts_mean += t[0] + t[1] + t[2];
        }
        let mean = if area > 0.0 { mean / area } else { pts_mean / (3.0 * ids.len().max(1) as f64) };
        let mut c = nalgebra::Matrix3::<f64>::zeros();
        for &f in ids {
            let t = &tris[f as usize];
            let a = 0.5 * (t[1] - t[0]).cross(t[2] - t[0]).length();
            let w = if area > 0.0 { a / 12.0 } else { 1.0 / 12.0 };
            let p: Vec<nalgebra::Vector3<f64>> =
                t.iter().map(|p| nalgebra::Vector3::new(p.x - mean.x, p.y - mean.y, p.z - mean.z)).collect();
            let s = p[0] + p[1] + p[2];
            c += w * (s * s.transpose() + p[0] * p[0].transpose() + p[1] * p[1].transpose() + p[2] * p[2].transpose());
        }
        let eig = nalgebra::SymmetricEigen::new(c);
        let mut ax: Vec<DVec3> = (0..3)
            .map(|i| {
                let v = eig.eigenvectors.column(i);
                DVec3::new(v[0], v[1], v[2])
            })
            .collect();
        // Re-orthonormalise (Gram–Schmidt) so the box is exactly a box in f64 terms.
        let u0 = ax[0].try_normalize().unwrap_or(DVec3::X);
        let u1 = (ax[1] - u0 * u0.dot(ax[1])).try_normalize().unwrap_or_else(|| u0.any_orthonormal_vector());
        let u2 = u0.cross(u1);
        ax = vec![u0, u1, u2];
        let axes = [ax[0], ax[1], ax[2]];
        let (mut lo, mut hi) = (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY));
        for &f in ids {
            for p in &tris[f as usize] {
                let q = DVec3::new(p.dot(axes[0]), p.dot(axes[1]), p.dot(axes[2]));
                lo = lo.min(q);
                hi = hi.max(q);
            }
        }
        let mid = 0.5 * (lo + hi);
        Obb { center: axes[0] * mid.x + axes[1] * mid.y + axes[2] * mid.z, axes, half: 0.5 * (hi - lo) }
    }
}

/// Build parameters.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ObbParams {
    /// Maximum primitives per leaf.
    pub leaf_size: usize,
}

impl Default for ObbParams {
    fn default() -> Self {
        ObbParams { leaf_size: 1 }
    }
}

/// The spelling of `obb:…`: `leaf=1`.
impl std::fmt::Display for ObbParams {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "leaf={}", self.leaf_size)
    }
}

/// Parses `leaf=…` (or nothing: the default).
impl std::str::FromStr for ObbParams {
    type Err = penumbra_accel::ParamError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let p = penumbra_accel::parse_params(s, |p: &mut ObbParams, k, v| {
            match k {
                "leaf" => p.leaf_size = penumbra_accel::parse_value(k, v)?,
                _ => return Err(penumbra_accel::ParamError::Unknown(k.into())),
            }
            Ok(())
        })?;
        Ok(p)
    }
}

/// The OBB tree.
#[derive(Clone, Debug)]
pub struct ObbTree {
    params: ObbParams,
    nodes: Vec<Node>,
    boxes: Vec<Obb>,
    prims: Vec<u32>,
    nfaces: usize,
    eps: f64,
}

impl ObbTree {
    /// Builds the tree.
    pub fn build(tris: &[[DVec3; 3]], params: ObbParams) -> ObbTree {
        let scene = Aabb::of_triangles(tris);
        let leaf = params.leaf_size.max(1);
        let mut t = ObbTree {
            params: ObbParams { leaf_size: leaf },
            nodes: Vec::new(),
            boxes: Vec::new(),
            prims: (0..tris.len() as u32).collect(),
            nfaces: tris.len(),
            eps: util::margin(&scene),
        };
        if tris.is_empty() {
            return t;
        }
        let mut prims = std::mem::take(&mut t.prims);
        t.nodes.push(Node { first: 0, count: 0 });
        t.boxes.push(Obb::fit(tris, &prims));
        let mut stack = vec![(0usize, 0usize, tris.len())];
        while let Some((node, lo, hi)) = stack.pop() {
            let ids = &mut prims[lo..hi];
            let b = t.boxes[node];
            let split = if ids.len() > leaf {
                // Split along the longest box axis at the mean centroid; median when that fails.
                let ax = b.axes[b.half.max_position()];
                let key = |f: u32| util::centroid(&tris[f as usize]).dot(ax);
                let mean = ids.iter().map(|&f| key(f)).sum::<f64>() / ids.len() as f64;
                let mut k = 0;
                for j in 0..ids.len() {
                    if key(ids[j]) < mean {
                        ids.swap(j, k);
                        k += 1;
                    }
                }
                if k == 0 || k == ids.len() {
                    util::splatter_split(ids, |f| util::centroid(&tris[f as usize]))
                } else {
                    Some(k)
                }
            } else {
                None
            };
            match split {
                None => t.nodes[node] = Node { first: lo as u32, count: (hi - lo) as u32 },
                Some(s) => {
                    let c = t.nodes.len();
                    t.nodes[node] = Node { first: c as u32, count: 0 };
                    t.nodes.push(Node { first: 0, count: 0 });
                    t.nodes.push(Node { first: 0, count: 0 });
                    t.boxes.push(Obb::fit(tris, &prims[lo..lo + s]));
                    t.boxes.push(Obb::fit(tris, &prims[lo + s..hi]));
                    stack.push((c + 1, lo + s, hi));
                    stack.push((c, lo, lo + s));
                }
            }
        }
        t.prims = prims;
        t
    }

    /// Node count.
    pub fn node_count(&self) -> usize {
        self.nodes.len()
    }

    /// The box of node `n` (0 is the root).
    pub fn node_box(&self, n: usize) -> Obb {
        self.boxes[n]
    }

    /// Checks the invariants: every face in exactly one leaf and inside the box
    /// of every node on its path (to the build margin), axes orthonormal, all
    /// nodes reachable.
    fn invariants(&self, tris: &[[DVec3; 3]]) -> Result<(), String> {
        if tris.len() != self.nfaces {
            return Err("triangle count differs from the build".into());
        }
        if self.nfaces == 0 {
            return Ok(());
        }
        let mut seen = vec![0u32; self.nfaces];
        let mut reached = vec![false; self.nodes.len()];
        let mut stack: Vec<(usize, Vec<usize>)> = vec![(0, vec![])];
        while let Some((n, mut path)) = stack.pop() {
            if std::mem::replace(&mut reached[n], true) {
                return Err(format!("node {n} reached twice"));
            }
            let b = &self.boxes[n];
            for i in 0..3 {
                for j in 0..3 {
                    let d = b.axes[i].dot(b.axes[j]) - if i == j { 1.0 } else { 0.0 };
                    if d.abs() > 1e-9 {
                        return Err(format!("node {n}: axes not orthonormal"));
                    }
                }
            }
            path.push(n);
            let node = self.nodes[n];
            if node.count == 0 {
                stack.push((node.first as usize + 1, path.clone()));
                stack.push((node.first as usize, path));
            } else {
                for &f in &self.prims[node.first as usize..(node.first + node.count) as usize] {
                    seen[f as usize] += 1;
                    for &a in &path {
                        let bx = &self.boxes[a];
                        for p in &tris[f as usize] {
                            let d = *p - bx.center;
                            for i in 0..3 {
                                if d.dot(bx.axes[i]).abs() > bx.half[i] + self.eps {
                                    return Err(format!("face {f} outside the box of node {a}"));
                                }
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

    fn traverse(&self, keep: impl Fn(&Obb) -> bool, scratch: &mut Scratch, out: &mut Vec<u32>, stats: &mut QueryStats) {
        util::traverse_bvh(&self.nodes, &self.prims, |n| keep(&self.boxes[n]), scratch, out, stats);
    }
}

impl Accelerator for ObbTree {
    fn validate(&self, tris: &[[DVec3; 3]]) -> Result<(), InvalidStructure> {
        check_count(self, tris)?;
        self.invariants(tris).map_err(|detail| InvalidStructure { structure: self.name(), detail })
    }
    fn faces(&self) -> usize {
        self.nfaces
    }
    fn name(&self) -> &'static str {
        "obb"
    }
    fn params(&self) -> String {
        self.params.to_string()
    }
    fn memory_bytes(&self) -> usize {
        std::mem::size_of::<Self>()
            + self.nodes.len() * std::mem::size_of::<Node>()
            + self.boxes.len() * std::mem::size_of::<Obb>()
            + self.prims.len() * 4
    }
    fn query_wedge(&self, q: &WedgeQuery, scratch: &mut Scratch, out: &mut Vec<u32>, stats: &mut QueryStats) {
        let eps = self.eps;
        self.traverse(|b| util::may_touch_wedge(q, eps, |n| b.project(n)), scratch, out, stats);
    }
    fn query_volume(&self, v: &ConvexVolume, scratch: &mut Scratch, out: &mut Vec<u32>, stats: &mut QueryStats) {
        let eps = self.eps;
        self.traverse(|b| util::may_touch_volume(v, eps, |n| b.project(n)), scratch, out, stats);
    }
}
