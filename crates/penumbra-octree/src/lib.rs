//! # penumbra-octree
//!
//! An octree built top-down as Hedley describes: a node is split into eight
//! while it holds more than `max_faces` faces and its side is at least
//! `min_size` (relative to the scene's largest side); face ids are copied into
//! every leaf the face touches (a conservative triangle–box test), which the
//! paper found favourable for discontinuity meshing. Queries de-duplicate
//! faces with the scratch stamps.
//!
//! Node tests against a wedge:
//! * [`NodeTest::Conservative`] — the paper's figure 6: the node must straddle
//!   the wedge plane and not lie wholly on the outer side of a bounding plane.
//! * [`NodeTest::Tight`] — the wedge polygon (plane ∩ bounding regions) is
//!   clipped to the node box; the node is kept only when something remains.
//!
//! Depends on `penumbra-geom` and `penumbra-accel` only.
//!
//! # Example
//! ```
//! use glam::DVec3;
//! use penumbra_accel::{Accelerator, QueryStats, Scratch, WedgeQuery};
//! use penumbra_geom::Plane;
//! use penumbra_octree::{Octree, OctreeParams};
//! let tris = vec![
//!     [DVec3::new(0.0, 0.0, 0.0), DVec3::new(1.0, 0.0, 0.0), DVec3::new(0.0, 1.0, 0.0)],
//!     [DVec3::new(5.0, 5.0, 5.0), DVec3::new(6.0, 5.0, 5.0), DVec3::new(5.0, 6.0, 5.0)],
//! ];
//! let oct = Octree::build(&tris, OctreeParams { max_faces: 1, ..OctreeParams::default() });
//! oct.validate(&tris).unwrap();
//! let q = WedgeQuery { plane: Plane { n: DVec3::Z, d: 5.0 }, regions: vec![] };
//! let (mut out, mut s, mut st) = (Vec::new(), Scratch::default(), QueryStats::default());
//! oct.query_wedge(&q, &mut s, &mut out, &mut st);
//! assert_eq!(out, vec![1]);
//! ```

use glam::DVec3;
use penumbra_accel::util::{self, Aabb};
use penumbra_accel::{Accelerator, ConvexVolume, InvalidStructure, QueryStats, Scratch, WedgeQuery, check_count};

/// Node-versus-wedge test.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum NodeTest {
    /// Plane straddle plus bounding planes (the paper's figure 6).
    #[default]
    Conservative,
    /// Clip the wedge polygon to the node box.
    Tight,
}

/// Build and query parameters.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct OctreeParams {
    /// Split nodes with more faces than this.
    pub max_faces: usize,
    /// Do not split nodes smaller than this fraction of the scene's largest side.
    pub min_size: f64,
    /// The node-versus-wedge test.
    pub test: NodeTest,
}

impl Default for OctreeParams {
    fn default() -> Self {
        OctreeParams { max_faces: 8, min_size: 1.0 / 256.0, test: NodeTest::Conservative }
    }
}

/// The spelling of `octree:…`: `max_faces=8,min_size=0.00390625,test=conservative`.
impl std::fmt::Display for OctreeParams {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let t = match self.test {
            NodeTest::Conservative => "conservative",
            NodeTest::Tight => "tight",
        };
        write!(f, "max_faces={},min_size={},test={t}", self.max_faces, self.min_size)
    }
}

/// Parses `max_faces=…,min_size=…,test=conservative|tight` (any subset, the
/// rest default) and validates it.
impl std::str::FromStr for OctreeParams {
    type Err = penumbra_accel::ParamError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        use penumbra_accel::{ParamError, parse_choice, parse_value};
        let p = penumbra_accel::parse_params(s, |p: &mut OctreeParams, k, v| {
            match k {
                "max_faces" => p.max_faces = parse_value(k, v)?,
                "min_size" => p.min_size = parse_value(k, v)?,
                "test" => {
                    let choices = [("conservative", NodeTest::Conservative), ("tight", NodeTest::Tight)];
                    p.test = parse_choice("test", v, &choices, "conservative or tight")?;
                }
                _ => return Err(ParamError::Unknown(k.into())),
            }
            Ok(())
        })?;
        p.validate()?;
        Ok(p)
    }
}

impl OctreeParams {
    /// Checks every parameter's range.
    pub fn validate(&self) -> Result<(), penumbra_accel::ParamError> {
        if !(self.min_size > 0.0 && self.min_size <= 1.0) {
            return Err(penumbra_accel::ParamError::Range {
                param: "min_size",
                expected: "in (0, 1]",
                value: self.min_size.to_string(),
            });
        }
        Ok(())
    }
}

/// A node: `count == u32::MAX` is an inner node whose eight children start at
/// `first`; otherwise a leaf over `faces[first .. first + count]`.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Node {
    lo: DVec3,
    side: f64,
    first: u32,
    count: u32,
}

const INNER: u32 = u32::MAX;

/// The octree.
#[derive(Clone, Debug)]
pub struct Octree {
    params: OctreeParams,
    nodes: Vec<Node>,
    faces: Vec<u32>,
    nfaces: usize,
    eps: f64,
}

impl Octree {
    /// [`Octree::build`], or the parameter that is out of range.
    pub fn try_build(tris: &[[DVec3; 3]], params: OctreeParams) -> Result<Octree, penumbra_accel::ParamError> {
        params.validate()?;
        Ok(Octree::build(tris, params))
    }

    /// Builds the octree over a triangle list.
    ///
    /// Panics when `params` fails [`OctreeParams::validate`]; [`Octree::try_build`]
    /// returns the error instead.
    pub fn build(tris: &[[DVec3; 3]], params: OctreeParams) -> Octree {
        if let Err(e) = params.validate() {
            panic!("{e}");
        }
        let b = Aabb::of_triangles(tris);
        let eps = util::margin(&b);
        let mut o = Octree { params, nodes: Vec::new(), faces: Vec::new(), nfaces: tris.len(), eps };
        if tris.is_empty() {
            return o;
        }
        let side = (b.hi - b.lo).max_element().max(1e-300) * (1.0 + 1e-9);
        let min_side = side * params.min_size;
        o.nodes.push(Node { lo: b.lo, side, first: 0, count: 0 });
        let mut work: Vec<(usize, Vec<u32>)> = vec![(0, (0..tris.len() as u32).collect())];
        while let Some((n, ids)) = work.pop() {
            let node = o.nodes[n];
            if ids.len() <= params.max_faces.max(1) || node.side * 0.5 < min_side {
                o.nodes[n].first = o.faces.len() as u32;
                o.nodes[n].count = ids.len() as u32;
                o.faces.extend_from_slice(&ids);
                continue;
            }
            let first = o.nodes.len();
            o.nodes[n].first = first as u32;
            o.nodes[n].count = INNER;
            let h = node.side * 0.5;
            for c in 0..8u32 {
                let lo = node.lo + DVec3::new((c & 1) as f64, ((c >> 1) & 1) as f64, ((c >> 2) & 1) as f64) * h;
                o.nodes.push(Node { lo, side: h, first: 0, count: 0 });
            }
            for c in (0..8).rev() {
                let cn = o.nodes[first + c];
                let bx = Aabb { lo: cn.lo, hi: cn.lo + DVec3::splat(cn.side) };
                let sub: Vec<u32> =
                    ids.iter().copied().filter(|&f| util::triangle_box_overlap(&tris[f as usize], &bx, eps)).collect();
                work.push((first + c, sub));
            }
        }
        o
    }

    /// Node count.
    pub fn node_count(&self) -> usize {
        self.nodes.len()
    }

    fn bx(&self, n: usize) -> Aabb {
        let nd = &self.nodes[n];
        Aabb { lo: nd.lo, hi: nd.lo + DVec3::splat(nd.side) }
    }

    /// Checks the invariants: children tile their parent, every face is in every
    /// leaf its triangle overlaps and in no leaf it misses (to the build margin),
    /// every node reachable.
    fn invariants(&self, tris: &[[DVec3; 3]]) -> Result<(), String> {
        if tris.len() != self.nfaces {
            return Err("triangle count differs from the build".into());
        }
        if self.nfaces == 0 {
            return Ok(());
        }
        let mut reached = vec![false; self.nodes.len()];
        let mut found = vec![false; self.nfaces];
        let mut stack = vec![0usize];
        while let Some(n) = stack.pop() {
            if std::mem::replace(&mut reached[n], true) {
                return Err(format!("node {n} reached twice"));
            }
            let nd = self.nodes[n];
            if nd.count == INNER {
                for c in 0..8 {
                    let cn = self.nodes[nd.first as usize + c];
                    if (cn.side - nd.side * 0.5).abs() > 1e-12 * nd.side {
                        return Err(format!("node {n}: child {c} has the wrong size"));
                    }
                    stack.push(nd.first as usize + c);
                }
            } else {
                let bx = self.bx(n);
                let here: Vec<u32> = self.faces[nd.first as usize..(nd.first + nd.count) as usize].to_vec();
                for &f in &here {
                    found[f as usize] = true;
                    if !util::triangle_box_overlap(&tris[f as usize], &bx, self.eps) {
                        return Err(format!("leaf {n} lists face {f}, which misses it"));
                    }
                }
                for (f, t) in tris.iter().enumerate() {
                    if util::triangle_box_overlap(t, &bx, self.eps) && !here.contains(&(f as u32)) {
                        return Err(format!("leaf {n} misses face {f}, which overlaps it"));
                    }
                }
            }
        }
        if let Some(n) = reached.iter().position(|r| !r) {
            return Err(format!("node {n} unreachable"));
        }
        if let Some(f) = found.iter().position(|x| !x) {
            return Err(format!("face {f} is in no leaf"));
        }
        Ok(())
    }

    fn traverse(
        &self,
        keep: impl Fn(&Aabb) -> bool,
        scratch: &mut Scratch,
        out: &mut Vec<u32>,
        stats: &mut QueryStats,
    ) {
        if self.nodes.is_empty() {
            return;
        }
        scratch.begin(self.nfaces);
        scratch.stack.push(0);
        while let Some(n) = scratch.stack.pop() {
            let n = n as usize;
            stats.nodes_visited += 1;
            if !keep(&self.bx(n)) {
                continue;
            }
            let nd = self.nodes[n];
            if nd.count == INNER {
                for c in (0..8).rev() {
                    scratch.stack.push(nd.first + c);
                }
            } else {
                for &f in &self.faces[nd.first as usize..(nd.first + nd.count) as usize] {
                    if scratch.first_visit(f) {
                        out.push(f);
                        stats.faces_returned += 1;
                    }
                }
            }
        }
    }
}

impl Accelerator for Octree {
    fn validate(&self, tris: &[[DVec3; 3]]) -> Result<(), InvalidStructure> {
        check_count(self, tris)?;
        self.invariants(tris).map_err(|detail| InvalidStructure { structure: self.name(), detail })
    }
    fn faces(&self) -> usize {
        self.nfaces
    }
    fn name(&self) -> &'static str {
        "octree"
    }
    fn params(&self) -> String {
        self.params.to_string()
    }
    fn memory_bytes(&self) -> usize {
        std::mem::size_of::<Self>() + self.nodes.len() * std::mem::size_of::<Node>() + self.faces.len() * 4
    }
    fn query_wedge(&self, q: &WedgeQuery, scratch: &mut Scratch, out: &mut Vec<u32>, stats: &mut QueryStats) {
        let eps = self.eps;
        match self.params.test {
            NodeTest::Conservative => {
                self.traverse(|b| util::may_touch_wedge(q, eps, |n| b.project(n)), scratch, out, stats)
            }
            NodeTest::Tight => {
                let root = self.bx(0);
                let polys = util::wedge_polygons(q, &root, eps);
                self.traverse(
                    |b| {
                        util::may_touch_wedge(q, eps, |n| b.project(n))
                            && polys.iter().any(|p| clip_to_box(p, &b.expanded(eps)))
                    },
                    scratch,
                    out,
                    stats,
                )
            }
        }
    }
    fn query_volume(&self, v: &ConvexVolume, scratch: &mut Scratch, out: &mut Vec<u32>, stats: &mut QueryStats) {
        let eps = self.eps;
        self.traverse(|b| util::may_touch_volume(v, eps, |n| b.project(n)), scratch, out, stats);
    }
}

/// Whether a convex planar polygon keeps any part inside a box.
fn clip_to_box(poly: &[DVec3], b: &Aabb) -> bool {
    let mut p = poly.to_vec();
    for (axis, lo, hi) in [(DVec3::X, b.lo.x, b.hi.x), (DVec3::Y, b.lo.y, b.hi.y), (DVec3::Z, b.lo.z, b.hi.z)] {
        p = util::clip_polygon(&p, &penumbra_geom::Plane { n: axis, d: hi }, 0.0);
        p = util::clip_polygon(&p, &penumbra_geom::Plane { n: -axis, d: -lo }, 0.0);
        if p.is_empty() {
            return false;
        }
    }
    true
}
