//! # penumbra-bsp
//!
//! A BSP tree over the scene's faces: at each node the fragment of largest area
//! becomes the splitter, the other fragments go to its front or back, and those
//! crossing its plane are split (the growth is counted, [`BspTree::fragments`]).
//! Fragments remember their original face, so queries return original face ids
//! (once each). Every node also keeps the bounds of its subtree, which culls
//! volume queries and tightens wedge queries.
//!
//! [`BspTree::query_wedge_ordered`] visits the faces **front to back from a
//! viewpoint** (the wedge apex): at each node the side containing the viewpoint
//! first, then the splitter's own fragments, then the far side; the visitor can
//! stop the traversal once the whole wedge is resolved (the paper's figure 3).
//!
//! Depends on `penumbra-geom` and `penumbra-accel` only.
//!
//! # Example
//! ```
//! use glam::DVec3;
//! use penumbra_accel::{Accelerator, QueryStats, Scratch, WedgeQuery};
//! use penumbra_bsp::BspTree;
//! use penumbra_geom::Plane;
//! let tris = vec![
//!     [DVec3::new(0.0, 0.0, 0.0), DVec3::new(1.0, 0.0, 0.0), DVec3::new(0.0, 1.0, 0.0)],
//!     [DVec3::new(5.0, 5.0, 5.0), DVec3::new(6.0, 5.0, 5.0), DVec3::new(5.0, 6.0, 5.0)],
//! ];
//! let bsp = BspTree::build(&tris);
//! bsp.validate(&tris).unwrap();
//! let q = WedgeQuery { plane: Plane { n: DVec3::Z, d: 5.0 }, regions: vec![] };
//! let (mut out, mut s, mut st) = (Vec::new(), Scratch::default(), QueryStats::default());
//! bsp.query_wedge(&q, &mut s, &mut out, &mut st);
//! assert_eq!(out, vec![1]);
//! ```

use glam::DVec3;
use penumbra_accel::util::{self, Aabb};
use penumbra_accel::{Accelerator, ConvexVolume, InvalidStructure, QueryStats, Scratch, WedgeQuery, check_count};
use penumbra_geom::Plane;

/// A convex fragment of an original face.
#[derive(Clone, Debug)]
struct Fragment {
    face: u32,
    pts: Vec<DVec3>,
}

/// A node: splitter plane, the fragments lying in it, children (`u32::MAX`: none).
#[derive(Clone, Debug)]
struct Node {
    plane: Plane,
    faces: Vec<u32>,
    front: u32,
    back: u32,
    bounds: Aabb,
}

const NONE: u32 = u32::MAX;

/// What a visitor of [`BspTree::query_wedge_ordered`] wants next.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Visit {
    /// Keep going.
    Continue,
    /// The wedge is resolved: stop.
    Stop,
}

/// The BSP tree.
#[derive(Clone, Debug)]
pub struct BspTree {
    nodes: Vec<Node>,
    nfaces: usize,
    fragments: usize,
    eps: f64,
}

fn area(p: &[DVec3]) -> f64 {
    let mut a = DVec3::ZERO;
    for i in 1..p.len().saturating_sub(1) {
        a += (p[i] - p[0]).cross(p[i + 1] - p[0]);
    }
    0.5 * a.length()
}

impl BspTree {
    /// Builds the tree (largest-area splitter).
    pub fn build(tris: &[[DVec3; 3]]) -> BspTree {
        let scene = Aabb::of_triangles(tris);
        let eps = util::margin(&scene);
        let mut t = BspTree { nodes: Vec::new(), nfaces: tris.len(), fragments: 0, eps };
        let frags: Vec<Fragment> =
            tris.iter().enumerate().map(|(f, tr)| Fragment { face: f as u32, pts: tr.to_vec() }).collect();
        if !frags.is_empty() {
            t.build_node(tris, frags);
        }
        t
    }

    /// The plane of face `f`: a splitter's plane is its original triangle's,
    /// not one through three points of its fragment (after clipping those can
    /// be nearly collinear, or repeat a point that lay on an earlier splitter,
    /// and give a plane the fragment does not lie in). It is
    /// [`Plane::spanning`] the triangle, which holds a needle or a degenerate
    /// triangle's three points too.
    fn face_plane(tris: &[[DVec3; 3]], f: u32) -> Plane {
        let [a, b, c] = tris[f as usize];
        Plane::spanning(a, b, c).unwrap_or(Plane { n: DVec3::Z, d: a.z })
    }

    fn build_node(&mut self, tris: &[[DVec3; 3]], mut frags: Vec<Fragment>) -> u32 {
        // Largest area first; ties by face id for determinism.
        let best = (0..frags.len())
            .max_by(|&a, &b| {
                area(&frags[a].pts).total_cmp(&area(&frags[b].pts)).then(frags[b].face.cmp(&frags[a].face))
            })
            .expect("non-empty");
        let sp = frags.swap_remove(best);
        let plane = Self::face_plane(tris, sp.face);
        let mut bounds = Aabb::of_triangles(std::iter::empty());
        let grow = |b: &mut Aabb, pts: &[DVec3]| {
            for p in pts {
                b.lo = b.lo.min(*p);
                b.hi = b.hi.max(*p);
            }
        };
        grow(&mut bounds, &sp.pts);
        let mut on = vec![sp.face];
        let (mut front, mut back) = (Vec::new(), Vec::new());
        let e = self.eps;
        for f in frags {
            grow(&mut bounds, &f.pts);
            let d: Vec<f64> = f.pts.iter().map(|p| plane.distance(*p)).collect();
            let above = d.iter().any(|&x| x > e);
            let below = d.iter().any(|&x| x < -e);
            match (above, below) {
                (false, false) => on.push(f.face),
                (true, false) => front.push(f),
                (false, true) => back.push(f),
                (true, true) => {
                    let fp = util::clip_polygon(&f.pts, &Plane { n: -plane.n, d: -plane.d }, 0.0);
                    let bp = util::clip_polygon(&f.pts, &plane, 0.0);
                    self.fragments += 1;
                    if fp.len() >= 3 {
                        front.push(Fragment { face: f.face, pts: fp });
                    }
                    if bp.len() >= 3 {
                        back.push(Fragment { face: f.face, pts: bp });
                    }
                }
            }
        }
        self.fragments += 1;
        on.sort_unstable();
        on.dedup();
        let id = self.nodes.len() as u32;
        self.nodes.push(Node { plane, faces: on, front: NONE, back: NONE, bounds });
        if !front.is_empty() {
            let c = self.build_node(tris, front);
            self.nodes[id as usize].front = c;
        }
        if !back.is_empty() {
            let c = self.build_node(tris, back);
            self.nodes[id as usize].back = c;
        }
        // Subtree bounds include the children's.
        let mut b = self.nodes[id as usize].bounds;
        for c in [self.nodes[id as usize].front, self.nodes[id as usize].back] {
            if c != NONE {
                let cb = self.nodes[c as usize].bounds;
                b.lo = b.lo.min(cb.lo);
                b.hi = b.hi.max(cb.hi);
            }
        }
        self.nodes[id as usize].bounds = b;
        id
    }

    /// Fragments stored after splitting (at least the number of faces).
    pub fn fragments(&self) -> usize {
        self.fragments
    }

    /// Node count.
    pub fn node_count(&self) -> usize {
        self.nodes.len()
    }

    /// Checks the invariants: every face appears in some node, every node's
    /// plane holds one of its faces (its splitter), every node's bounds
    /// contain its children's, every node reachable once.
    fn invariants(&self, tris: &[[DVec3; 3]]) -> Result<(), String> {
        if tris.len() != self.nfaces {
            return Err("triangle count differs from the build".into());
        }
        if self.nfaces == 0 {
            return Ok(());
        }
        let mut seen = vec![false; self.nfaces];
        let mut reached = vec![false; self.nodes.len()];
        let mut stack = vec![0u32];
        while let Some(n) = stack.pop() {
            if std::mem::replace(&mut reached[n as usize], true) {
                return Err(format!("node {n} reached twice"));
            }
            let node = &self.nodes[n as usize];
            for &f in &node.faces {
                seen[f as usize] = true;
            }
            for c in [node.front, node.back] {
                if c != NONE {
                    let cb = &self.nodes[c as usize].bounds;
                    if (cb.lo.cmplt(node.bounds.lo - DVec3::splat(self.eps))
                        | cb.hi.cmpgt(node.bounds.hi + DVec3::splat(self.eps)))
                    .any()
                    {
                        return Err(format!("node {n}: child {c} outside its bounds"));
                    }
                    stack.push(c);
                }
            }
        }
        if let Some(n) = reached.iter().position(|r| !r) {
            return Err(format!("node {n} unreachable"));
        }
        // Every node's plane is the plane of one of its faces (its splitter):
        // that face's three vertices lie in it.
        for (n, node) in self.nodes.iter().enumerate() {
            let in_plane = |f: &u32| tris[*f as usize].iter().all(|p| node.plane.distance(*p).abs() <= self.eps);
            if !node.faces.iter().any(in_plane) {
                return Err(format!("node {n}: no face of {:?} lies in its plane", node.faces));
            }
        }
        // Every face ends, as a whole or as fragments, in the plane of some node.
        if let Some(f) = seen.iter().position(|x| !x) {
            return Err(format!("face {f} is in no node"));
        }
        Ok(())
    }

    /// Visits the faces that may touch the wedge, front to back from `eye`;
    /// the visitor returns [`Visit::Stop`] to end the traversal.
    pub fn query_wedge_ordered(
        &self,
        q: &WedgeQuery,
        eye: DVec3,
        scratch: &mut Scratch,
        stats: &mut QueryStats,
        visit: &mut dyn FnMut(u32) -> Visit,
    ) {
        if self.nodes.is_empty() {
            return;
        }
        let e = self.eps;
        let polys = util::wedge_polygons(q, &self.nodes[0].bounds, e);
        scratch.begin(self.nfaces);
        // Stack entries: node to expand (tag 0) or node whose own faces to emit (tag 1).
        let mut stack: Vec<(u32, u8, Vec<usize>)> = vec![(0, 0, (0..polys.len()).collect())];
        while let Some((n, tag, live)) = stack.pop() {
            let node = &self.nodes[n as usize];
            if tag == 1 {
                for &f in &node.faces {
                    if scratch.first_visit(f) {
                        stats.faces_returned += 1;
                        if visit(f) == Visit::Stop {
                            return;
                        }
                    }
                }
                continue;
            }
            stats.nodes_visited += 1;
            if live.is_empty() || !util::may_touch_wedge(q, e, |d| node.bounds.project(d)) {
                continue;
            }
            // Which query polygons reach each side of the splitter.
            let (mut fr, mut bk, mut onp) = (Vec::new(), Vec::new(), false);
            for &i in &live {
                let (mut a, mut b) = (false, false);
                for p in &polys[i] {
                    let d = node.plane.distance(*p);
                    a |= d > -e;
                    b |= d < e;
                }
                if a {
                    fr.push(i);
                }
                if b {
                    bk.push(i);
                }
                onp |= a && b;
            }
            let eye_front = node.plane.distance(eye) >= 0.0;
            let (near, far) =
                if eye_front { ((node.front, fr), (node.back, bk)) } else { ((node.back, bk), (node.front, fr)) };
            // Pushed in reverse order of visiting.
            if far.0 != NONE && !far.1.is_empty() {
                stack.push((far.0, 0, far.1));
            }
            if onp {
                stack.push((n, 1, Vec::new()));
            }
            if near.0 != NONE && !near.1.is_empty() {
                stack.push((near.0, 0, near.1));
            }
        }
    }
}

impl Accelerator for BspTree {
    fn validate(&self, tris: &[[DVec3; 3]]) -> Result<(), InvalidStructure> {
        check_count(self, tris)?;
        self.invariants(tris).map_err(|detail| InvalidStructure { structure: self.name(), detail })
    }
    fn faces(&self) -> usize {
        self.nfaces
    }
    fn name(&self) -> &'static str {
        "bsp"
    }
    fn params(&self) -> String {
        format!("splitter=largest_area,fragments={}", self.fragments)
    }
    fn memory_bytes(&self) -> usize {
        std::mem::size_of::<Self>()
            + self.nodes.iter().map(|n| std::mem::size_of::<Node>() + n.faces.len() * 4).sum::<usize>()
    }
    fn query_wedge(&self, q: &WedgeQuery, scratch: &mut Scratch, out: &mut Vec<u32>, stats: &mut QueryStats) {
        // Any viewpoint gives a complete traversal; the plane's own point is as good as any.
        let eye = q.plane.n * q.plane.d;
        self.query_wedge_ordered(q, eye, scratch, stats, &mut |f| {
            out.push(f);
            Visit::Continue
        });
    }
    fn query_volume(&self, v: &ConvexVolume, scratch: &mut Scratch, out: &mut Vec<u32>, stats: &mut QueryStats) {
        if self.nodes.is_empty() {
            return;
        }
        scratch.begin(self.nfaces);
        let e = self.eps;
        scratch.stack.push(0);
        while let Some(n) = scratch.stack.pop() {
            let node = &self.nodes[n as usize];
            stats.nodes_visited += 1;
            if !util::may_touch_volume(v, e, |d| node.bounds.project(d)) {
                continue;
            }
            for &f in &node.faces {
                if scratch.first_visit(f) {
                    out.push(f);
                    stats.faces_returned += 1;
                }
            }
            for c in [node.back, node.front] {
                if c != NONE {
                    scratch.stack.push(c);
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn layers() -> Vec<[DVec3; 3]> {
        // Three parallel faces at z = 3, 1, 2 (in that order in the list), each crossing x = 0.
        [3.0, 1.0, 2.0]
            .iter()
            .map(|&z| [DVec3::new(-1.0, -1.0, z), DVec3::new(1.0, -1.0, z), DVec3::new(0.0, 1.0, z)])
            .collect()
    }

    fn order(eye: DVec3, stop_after: usize) -> Vec<u32> {
        let tris = layers();
        let bsp = BspTree::build(&tris);
        bsp.validate(&tris).unwrap();
        let q = WedgeQuery { plane: Plane { n: DVec3::X, d: 0.0 }, regions: vec![] };
        let (mut s, mut st) = (Scratch::default(), QueryStats::default());
        let mut seen = Vec::new();
        bsp.query_wedge_ordered(&q, eye, &mut s, &mut st, &mut |f| {
            seen.push(f);
            if seen.len() == stop_after { Visit::Stop } else { Visit::Continue }
        });
        seen
    }

    #[test]
    fn traversal_is_front_to_back_and_stops() {
        assert_eq!(order(DVec3::new(0.0, 0.0, -10.0), 99), vec![1, 2, 0]);
        assert_eq!(order(DVec3::new(0.0, 0.0, 10.0), 99), vec![0, 2, 1]);
        assert_eq!(order(DVec3::new(0.0, 0.0, -10.0), 1), vec![1]);
    }

    /// A soup found by CI: face 2's fragment left after the splits
    /// by faces 0 and 1 starts with a vertex that lay on face 1's plane, and
    /// the node's plane taken through its first three points was face 1's
    /// plane reversed. A sliver wedge query in z = 0 along the line through
    /// (2, 0) and (0, 4.5) crosses face 2 but straddles no plane of the node
    /// holding it: the face was dropped.
    #[test]
    fn splitter_planes_are_their_faces_planes() {
        let tris = vec![
            [
                DVec3::new(0.0, 3.0, 4.0),
                DVec3::new(3.0, -3.280017217892483, 3.549915985759614),
                DVec3::new(-4.0, -1.0, -4.0),
            ],
            [DVec3::new(1.0, -2.0, 2.0), DVec3::new(-3.0, 4.0, -2.0), DVec3::new(3.0, 2.0, 4.0)],
            [DVec3::new(3.0, 2.0, 4.0), DVec3::new(0.0, 0.0, 2.0), DVec3::new(0.0, 1.0, -4.0)],
        ];
        let bsp = BspTree::build(&tris);
        bsp.validate(&tris).unwrap();
        assert!(bsp.fragments() > tris.len(), "the soup is split");
        // The wedge's plane z = 0 and its slab |n · x − d| ≤ 0 around the line.
        let n = DVec3::new(0.9138115486202572, 0.4061384660534477, 0.0);
        let side = |n: DVec3, d: f64| Plane { n, d };
        let q = WedgeQuery {
            plane: Plane { n: DVec3::NEG_Z, d: 0.0 },
            regions: vec![vec![side(n, 1.8276230972405143), side(-n, -1.8276230972405143)]],
        };
        let (mut out, mut s, mut st) = (Vec::new(), Scratch::default(), QueryStats::default());
        bsp.query_wedge(&q, &mut s, &mut out, &mut st);
        // Face 2 meets the line at about (1.376, 1.404, 0).
        assert!(out.contains(&2), "face 2 dropped: {out:?}");
    }

    #[test]
    fn validate_finds_a_plane_that_holds_none_of_its_faces() {
        let tris = layers();
        let mut bsp = BspTree::build(&tris);
        bsp.validate(&tris).unwrap();
        bsp.nodes[0].plane = Plane { n: DVec3::X, d: 0.5 };
        let err = bsp.validate(&tris).unwrap_err();
        assert!(err.detail.contains("no face of"), "{err}");
    }

    #[test]
    fn a_degenerate_face_gets_a_plane_through_its_points() {
        let tris = vec![
            [DVec3::new(0.0, 0.0, 1.0), DVec3::new(1.0, 1.0, 2.0), DVec3::new(2.0, 2.0, 3.0)],
            [DVec3::new(-1.0, -1.0, 0.0), DVec3::new(3.0, -1.0, 0.0), DVec3::new(-1.0, 3.0, 0.0)],
        ];
        let p = BspTree::face_plane(&tris, 0);
        assert!(tris[0].iter().all(|x| p.distance(*x).abs() < 1e-12), "{p:?}");
        BspTree::build(&tris).validate(&tris).unwrap();
    }
}
