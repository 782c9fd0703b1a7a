//! # penumbra-accel
//!
//! The one [`Accelerator`] trait every acceleration structure implements, the
//! query types it answers ([`WedgeQuery`], [`ConvexVolume`]), per-query
//! counters ([`QueryStats`]), a reusable [`Scratch`] buffer, and the reference
//! implementation [`BruteForce`].
//!
//! Depends on `penumbra-geom` only, so a downstream user can take geom + accel +
//! one structure crate and nothing else; it must not depend on scenes, events
//! or propagation.
//!
//! # Contract
//! A query returns **every** face that intersects the query region (at most
//! once per query); it may return more. Exact tests downstream reject the
//! extras, so an accelerator changes `faces_tested`, never `events`, `curves`
//! or `faces_intersected`.
//!
//! ```
//! use glam::DVec3;
//! use penumbra_accel::{Accelerator, BruteForce, QueryStats, Scratch, WedgeQuery};
//! use penumbra_geom::Plane;
//! let tris = vec![[DVec3::ZERO, DVec3::X, DVec3::Y]];
//! let bf = BruteForce::build(&tris);
//! let q = WedgeQuery { plane: Plane::from_points(DVec3::ZERO, DVec3::X, DVec3::Z).unwrap(), regions: vec![] };
//! let (mut out, mut scratch, mut stats) = (Vec::new(), Scratch::default(), QueryStats::default());
//! bf.query_wedge(&q, &mut scratch, &mut out, &mut stats);
//! assert_eq!(out, vec![0]);
//! ```

pub mod util;

use glam::DVec3;
use penumbra_geom::Plane;

/// A structure's parameters that cannot be used (each structure's
/// `Params::from_str` and `Params::validate`).
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum ParamError {
    /// A value outside its range.
    #[error("{param} must be {expected}, got {value}")]
    Range {
        /// The parameter's name in the `name:params` spelling (`k`, `res`, …).
        param: &'static str,
        /// What it must be.
        expected: &'static str,
        /// What it was.
        value: String,
    },
    /// A value that does not parse.
    #[error("invalid value `{value}` for `{param}`")]
    Invalid {
        /// The parameter.
        param: String,
        /// The value given.
        value: String,
    },
    /// A parameter the structure does not have.
    #[error("unknown parameter `{0}`")]
    Unknown(String),
    /// A part of the spelling that is not `key=value`.
    #[error("`{0}` is not key=value")]
    Syntax(String),
}

/// A structure whose invariants do not hold over the triangles it is asked
/// to answer for ([`Accelerator::validate`]): what failed, in words.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("{structure}: {detail}")]
pub struct InvalidStructure {
    /// The structure's [`Accelerator::name`].
    pub structure: &'static str,
    /// The invariant that fails, naming the node or face.
    pub detail: String,
}

/// The `key=value` pairs of a parameter spelling such as `k=6,leaf=1`
/// (empty parts ignored, spaces trimmed).
pub fn key_values(s: &str) -> Result<Vec<(&str, &str)>, ParamError> {
    s.split(',')
        .map(str::trim)
        .filter(|p| !p.is_empty())
        .map(|p| p.split_once('=').map(|(k, v)| (k.trim(), v.trim())).ok_or_else(|| ParamError::Syntax(p.into())))
        .collect()
}

/// Parameters from their spelling: the defaults, then `set(params, key,
/// value)` for each `key=value` pair (`set` answers
/// [`ParamError::Unknown`] for a key the structure does not have).
pub fn parse_params<P: Default>(
    s: &str,
    mut set: impl FnMut(&mut P, &str, &str) -> Result<(), ParamError>,
) -> Result<P, ParamError> {
    let mut p = P::default();
    for (k, v) in key_values(s)? {
        set(&mut p, k, v)?;
    }
    Ok(p)
}

/// The value `v` of parameter `param`, parsed.
pub fn parse_value<T: std::str::FromStr>(param: &str, v: &str) -> Result<T, ParamError> {
    v.parse().map_err(|_| ParamError::Invalid { param: param.into(), value: v.into() })
}

/// The value `v` of the keyword parameter `param`: the choice named `v`
/// (`expected` lists the names, for the error).
pub fn parse_choice<T: Copy>(
    param: &'static str,
    v: &str,
    choices: &[(&str, T)],
    expected: &'static str,
) -> Result<T, ParamError> {
    choices.iter().find(|(name, _)| *name == v).map(|&(_, c)| c).ok_or_else(|| ParamError::Range {
        param,
        expected,
        value: v.into(),
    })
}

/// A planar wedge query: the wedge plane, and a union of convex regions of it,
/// each given by planes it lies below (`n · x ≤ d`). An empty `regions` means the
/// whole plane. A face can only matter when it touches the plane inside one of
/// the regions.
#[derive(Clone, Debug, PartialEq)]
pub struct WedgeQuery {
    /// The plane of the wedge.
    pub plane: Plane,
    /// Convex regions (intersections of half-spaces) covering the wedge.
    pub regions: Vec<Vec<Plane>>,
}

/// A convex volume: the intersection of the half-spaces below its planes
/// (shafts and selection pyramids).
#[derive(Clone, Debug, PartialEq, Default)]
pub struct ConvexVolume {
    /// Bounding planes, normals pointing outwards.
    pub planes: Vec<Plane>,
}

/// Deterministic per-query counters.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct QueryStats {
    /// Nodes (or cells) visited.
    pub nodes_visited: u64,
    /// Faces returned.
    pub faces_returned: u64,
}

impl QueryStats {
    /// Adds another query's counters.
    pub fn add(&mut self, o: &QueryStats) {
        self.nodes_visited += o.nodes_visited;
        self.faces_returned += o.faces_returned;
    }
}

/// Reusable per-thread buffers so that queries do not allocate in the hot loop.
#[derive(Clone, Debug, Default)]
pub struct Scratch {
    /// Traversal stack.
    pub stack: Vec<u32>,
    /// Per-face stamp for de-duplication.
    pub mark: Vec<u32>,
    /// Current stamp.
    pub stamp: u32,
}

impl Scratch {
    /// Starts a new query over `nfaces` faces; returns the stamp to mark with.
    pub fn begin(&mut self, nfaces: usize) -> u32 {
        if self.mark.len() < nfaces {
            self.mark.resize(nfaces, 0);
        }
        self.stamp = self.stamp.wrapping_add(1);
        if self.stamp == 0 {
            self.mark.iter_mut().for_each(|m| *m = 0);
            self.stamp = 1;
        }
        self.stack.clear();
        self.stamp
    }

    /// Whether item `i` is seen for the first time since [`Scratch::begin`]
    /// (and marks it seen).
    #[inline]
    pub fn first_visit(&mut self, i: u32) -> bool {
        std::mem::replace(&mut self.mark[i as usize], self.stamp) != self.stamp
    }
}

/// An acceleration structure over a fixed list of triangles (face ids are
/// indices into that list).
pub trait Accelerator: Send + Sync {
    /// Short name (`brute`, `voxel`, …).
    fn name(&self) -> &'static str;
    /// Parameters as `k=v,…` (empty when there are none).
    fn params(&self) -> String;
    /// Memory held by the structure, in bytes.
    fn memory_bytes(&self) -> usize;
    /// How many faces it was built over (face ids are `0..faces()`);
    /// `propagate::run` checks it against the scene.
    fn faces(&self) -> usize;
    /// Checks the structure's invariants against the triangles it is to
    /// answer for (the list it was built over): the face count, every face
    /// reachable, every bound holding its faces and children. The first
    /// failure is named; `propagate::run` checks it before any query.
    fn validate(&self, tris: &[[DVec3; 3]]) -> Result<(), InvalidStructure>;
    /// Appends to `out` every face that may intersect the wedge (see the crate docs).
    fn query_wedge(&self, q: &WedgeQuery, scratch: &mut Scratch, out: &mut Vec<u32>, stats: &mut QueryStats);
    /// Appends to `out` every face that may intersect the volume.
    fn query_volume(&self, q: &ConvexVolume, scratch: &mut Scratch, out: &mut Vec<u32>, stats: &mut QueryStats);
}

/// The check every structure's [`Accelerator::validate`] starts with: it
/// holds as many faces as `tris`.
pub fn check_count(a: &dyn Accelerator, tris: &[[DVec3; 3]]) -> Result<(), InvalidStructure> {
    if a.faces() == tris.len() {
        Ok(())
    } else {
        Err(InvalidStructure {
            structure: a.name(),
            detail: format!("built over {} faces, asked for {}", a.faces(), tris.len()),
        })
    }
}

/// The reference: every query returns every face.
#[derive(Clone, Debug)]
pub struct BruteForce {
    n: u32,
}

impl BruteForce {
    /// Builds over a triangle list.
    pub fn build(tris: &[[DVec3; 3]]) -> BruteForce {
        BruteForce { n: tris.len() as u32 }
    }
}

impl Accelerator for BruteForce {
    fn faces(&self) -> usize {
        self.n as usize
    }
    fn validate(&self, tris: &[[DVec3; 3]]) -> Result<(), InvalidStructure> {
        check_count(self, tris)
    }
    fn name(&self) -> &'static str {
        "brute"
    }
    fn params(&self) -> String {
        String::new()
    }
    fn memory_bytes(&self) -> usize {
        std::mem::size_of::<Self>()
    }
    fn query_wedge(&self, _q: &WedgeQuery, _s: &mut Scratch, out: &mut Vec<u32>, stats: &mut QueryStats) {
        out.extend(0..self.n);
        stats.nodes_visited += 1;
        stats.faces_returned += self.n as u64;
    }
    fn query_volume(&self, _q: &ConvexVolume, _s: &mut Scratch, out: &mut Vec<u32>, stats: &mut QueryStats) {
        out.extend(0..self.n);
        stats.nodes_visited += 1;
        stats.faces_returned += self.n as u64;
    }
}

/// Any structure with a conservative floating-point test of each returned
/// triangle against the query (the "leaf refinement" of ray tracers' BVHs):
/// fewer faces reach the exact test, at the cost of storing the triangles.
/// Conservative like the structure it wraps (the margin only ever keeps faces).
pub struct Refined<A> {
    inner: A,
    tris: Vec<[DVec3; 3]>,
    eps: f64,
    volumes: bool,
}

impl<A: Accelerator> Refined<A> {
    /// Wraps `inner`, built over the same `tris`.
    pub fn new(inner: A, tris: &[[DVec3; 3]]) -> Refined<A> {
        let b = util::Aabb::of_triangles(tris);
        Refined { inner, tris: tris.to_vec(), eps: util::margin(&b), volumes: true }
    }

    /// Wraps `inner`, refining wedge queries only: volume queries return what
    /// `inner` returns (for callers that test volume candidates against the
    /// volume themselves, as EEE propagation does, the refinement of volume
    /// queries repeats that work).
    pub fn wedges_only(inner: A, tris: &[[DVec3; 3]]) -> Refined<A> {
        Refined { volumes: false, ..Refined::new(inner, tris) }
    }

    /// The wrapped structure.
    pub fn inner(&self) -> &A {
        &self.inner
    }

    /// Keeps, among the faces appended to `out` after `start`, those whose
    /// triangle passes `test`.
    fn keep_from(&self, start: usize, out: &mut Vec<u32>, stats: &mut QueryStats, test: impl Fn(&[DVec3; 3]) -> bool) {
        // Only the faces this query appended (from `start` on) are filtered.
        let mut i = 0;
        out.retain(|&f| {
            i += 1;
            i <= start || test(&self.tris[f as usize])
        });
        stats.faces_returned -= (i - out.len()) as u64;
    }
}

impl<A: Accelerator> Accelerator for Refined<A> {
    fn faces(&self) -> usize {
        self.inner.faces()
    }
    fn validate(&self, tris: &[[DVec3; 3]]) -> Result<(), InvalidStructure> {
        // Its refinement tests its own copy of the triangles: the same ones.
        if self.tris.as_slice() != tris {
            return Err(InvalidStructure {
                structure: self.name(),
                detail: "the refinement's triangles differ from the ones given".into(),
            });
        }
        self.inner.validate(tris)
    }
    fn name(&self) -> &'static str {
        self.inner.name()
    }
    fn params(&self) -> String {
        let p = self.inner.params();
        let r = if self.volumes { "refine=1" } else { "refine=wedge" };
        if p.is_empty() { r.into() } else { format!("{p},{r}") }
    }
    fn memory_bytes(&self) -> usize {
        self.inner.memory_bytes() + self.tris.len() * std::mem::size_of::<[DVec3; 3]>()
    }
    fn query_wedge(&self, q: &WedgeQuery, scratch: &mut Scratch, out: &mut Vec<u32>, stats: &mut QueryStats) {
        let start = out.len();
        self.inner.query_wedge(q, scratch, out, stats);
        self.keep_from(start, out, stats, |t| util::triangle_may_touch_wedge(t, q, self.eps));
    }
    fn query_volume(&self, v: &ConvexVolume, scratch: &mut Scratch, out: &mut Vec<u32>, stats: &mut QueryStats) {
        let start = out.len();
        self.inner.query_volume(v, scratch, out, stats);
        if self.volumes {
            self.keep_from(start, out, stats, |t| util::triangle_may_touch_volume(t, v, self.eps));
        }
    }
}
