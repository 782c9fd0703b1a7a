//! # penumbra-voxel
//!
//! A uniform voxel grid over the scene's bounding box with `resolution` cells
//! per axis (the paper used 20, 30 and 50). Each cell lists the faces that
//! overlap it (conservative triangle–box test). A wedge query is
//! **scan-converted**: its polygons (wedge plane ∩ bounding regions ∩ grid
//! box) are rasterised column by column along the dominant axis of the plane
//! normal — each column clips the polygon to its slab and visits the cells of
//! the remaining z-range — rather than testing every cell's box. A volume query
//! visits the cells of the volume's extent that are not wholly outside a plane.
//!
//! Depends on `penumbra-geom` and `penumbra-accel` only.
//!
//! # Example
//! ```
//! use glam::DVec3;
//! use penumbra_accel::{Accelerator, QueryStats, Scratch, WedgeQuery};
//! use penumbra_geom::Plane;
//! use penumbra_voxel::{VoxelGrid, VoxelParams};
//! let tris = vec![
//!     [DVec3::new(0.0, 0.0, 0.0), DVec3::new(1.0, 0.0, 0.0), DVec3::new(0.0, 1.0, 0.0)],
//!     [DVec3::new(5.0, 5.0, 5.0), DVec3::new(6.0, 5.0, 5.0), DVec3::new(5.0, 6.0, 5.0)],
//! ];
//! let grid = VoxelGrid::build(&tris, VoxelParams { resolution: 8 });
//! grid.validate(&tris).unwrap();
//! let q = WedgeQuery { plane: Plane { n: DVec3::Z, d: 5.0 }, regions: vec![] };
//! let (mut out, mut s, mut st) = (Vec::new(), Scratch::default(), QueryStats::default());
//! grid.query_wedge(&q, &mut s, &mut out, &mut st);
//! assert_eq!(out, vec![1]);
//! ```

use glam::DVec3;
use penumbra_accel::util::{self, Aabb};
use penumbra_accel::{Accelerator, ConvexVolume, InvalidStructure, QueryStats, Scratch, WedgeQuery, check_count};
use penumbra_geom::Plane;

/// Grid parameters.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct VoxelParams {
    /// Cells per axis.
    pub resolution: usize,
}

impl Default for VoxelParams {
    fn default() -> Self {
        VoxelParams { resolution: 30 }
    }
}

/// The spelling of `voxel:…`: `res=30`.
impl std::fmt::Display for VoxelParams {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "res={}", self.resolution)
    }
}

/// Parses `res=…` (or nothing: the default) and validates it.
impl std::str::FromStr for VoxelParams {
    type Err = penumbra_accel::ParamError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let p = penumbra_accel::parse_params(s, |p: &mut VoxelParams, k, v| {
            match k {
                "res" => p.resolution = penumbra_accel::parse_value(k, v)?,
                _ => return Err(penumbra_accel::ParamError::Unknown(k.into())),
            }
            Ok(())
        })?;
        p.validate()?;
        Ok(p)
    }
}

impl VoxelParams {
    /// Checks every parameter's range.
    pub fn validate(&self) -> Result<(), penumbra_accel::ParamError> {
        if self.resolution == 0 || self.resolution > 512 {
            return Err(penumbra_accel::ParamError::Range {
                param: "res",
                expected: "in 1..=512",
                value: self.resolution.to_string(),
            });
        }
        Ok(())
    }
}

/// The voxel grid: cells in x-fastest order, face lists in CSR form.
#[derive(Clone, Debug)]
pub struct VoxelGrid {
    params: VoxelParams,
    bounds: Aabb,
    cell: DVec3,
    start: Vec<u32>,
    faces: Vec<u32>,
    nfaces: usize,
    eps: f64,
}

impl VoxelGrid {
    /// [`VoxelGrid::build`], or the parameter that is out of range.
    pub fn try_build(tris: &[[DVec3; 3]], params: VoxelParams) -> Result<VoxelGrid, penumbra_accel::ParamError> {
        params.validate()?;
        Ok(VoxelGrid::build(tris, params))
    }

    /// Builds the grid.
    ///
    /// Panics when `params` fails [`VoxelParams::validate`]; [`VoxelGrid::try_build`]
    /// returns the error instead.
    pub fn build(tris: &[[DVec3; 3]], params: VoxelParams) -> VoxelGrid {
        if let Err(e) = params.validate() {
            panic!("{e}");
        }
        let r = params.resolution.max(1);
        let mut b = Aabb::of_triangles(tris);
        if tris.is_empty() {
            b = Aabb { lo: DVec3::ZERO, hi: DVec3::ONE };
        }
        let eps = util::margin(&b);
        let ext = (b.hi - b.lo).max(DVec3::splat(b.diagonal().max(1e-300) * 1e-6));
        let b = Aabb { lo: b.lo - ext * 1e-9, hi: b.lo + ext * (1.0 + 1e-9) };
        let cell = (b.hi - b.lo) / r as f64;
        let mut lists: Vec<Vec<u32>> = vec![Vec::new(); r * r * r];
        let g = VoxelGrid {
            params: VoxelParams { resolution: r },
            bounds: b,
            cell,
            start: Vec::new(),
            faces: Vec::new(),
            nfaces: tris.len(),
            eps,
        };
        for (f, t) in tris.iter().enumerate() {
            let tb = Aabb::of_triangles([t]);
            let (lo, hi) = (g.cell_of(tb.lo - DVec3::splat(eps)), g.cell_of(tb.hi + DVec3::splat(eps)));
            for z in lo[2]..=hi[2] {
                for y in lo[1]..=hi[1] {
                    for x in lo[0]..=hi[0] {
                        if util::triangle_box_overlap(t, &g.cell_box([x, y, z]), eps) {
                            lists[g.index([x, y, z])].push(f as u32);
                        }
                    }
                }
            }
        }
        let mut start = Vec::with_capacity(lists.len() + 1);
        let mut faces = Vec::new();
        for l in &lists {
            start.push(faces.len() as u32);
            faces.extend_from_slice(l);
        }
        start.push(faces.len() as u32);
        VoxelGrid { start, faces, ..g }
    }

    #[inline]
    fn index(&self, c: [usize; 3]) -> usize {
        let r = self.params.resolution;
        (c[2] * r + c[1]) * r + c[0]
    }

    /// The cell containing `p`, clamped to the grid.
    #[inline]
    fn cell_of(&self, p: DVec3) -> [usize; 3] {
        let r = self.params.resolution;
        let q = (p - self.bounds.lo) / self.cell;
        let c = |v: f64| if v.is_nan() || v < 0.0 { 0 } else { (v.floor() as usize).min(r - 1) };
        [c(q.x), c(q.y), c(q.z)]
    }

    fn cell_box(&self, c: [usize; 3]) -> Aabb {
        let lo = self.bounds.lo + DVec3::new(c[0] as f64, c[1] as f64, c[2] as f64) * self.cell;
        Aabb { lo, hi: lo + self.cell }
    }

    /// Checks the invariants: every face is listed in exactly the cells it
    /// overlaps (to the build margin) and lies inside the grid.
    fn invariants(&self, tris: &[[DVec3; 3]]) -> Result<(), String> {
        if tris.len() != self.nfaces {
            return Err("triangle count differs from the build".into());
        }
        let r = self.params.resolution;
        let mut found = vec![false; self.nfaces];
        for z in 0..r {
            for y in 0..r {
                for x in 0..r {
                    let i = self.index([x, y, z]);
                    let here = &self.faces[self.start[i] as usize..self.start[i + 1] as usize];
                    let bx = self.cell_box([x, y, z]);
                    for &f in here {
                        found[f as usize] = true;
                        if !util::triangle_box_overlap(&tris[f as usize], &bx, self.eps) {
                            return Err(format!("cell {x},{y},{z} lists face {f}, which misses it"));
                        }
                    }
                }
            }
        }
        for (f, t) in tris.iter().enumerate() {
            for p in t {
                if (p.cmplt(self.bounds.lo) | p.cmpgt(self.bounds.hi)).any() {
                    return Err(format!("face {f} lies outside the grid"));
                }
            }
        }
        if let Some(f) = found.iter().position(|x| !x) {
            return Err(format!("face {f} is in no cell"));
        }
        Ok(())
    }

    fn emit(&self, c: [usize; 3], scratch: &mut Scratch, out: &mut Vec<u32>, stats: &mut QueryStats) {
        let i = self.index(c);
        stats.nodes_visited += 1;
        for &f in &self.faces[self.start[i] as usize..self.start[i + 1] as usize] {
            if scratch.first_visit(f) {
                out.push(f);
                stats.faces_returned += 1;
            }
        }
    }

    /// Rasterises a convex planar polygon with normal `n` into the grid.
    fn scan(&self, poly: &[DVec3], n: DVec3, scratch: &mut Scratch, out: &mut Vec<u32>, stats: &mut QueryStats) {
        let e = self.eps;
        let k = n.abs().max_position();
        let (i, j) = ((k + 1) % 3, (k + 2) % 3);
        let pb = Aabb::of_triangles(poly.windows(1).map(|w| &w[0]).map(|p| [*p, *p, *p]).collect::<Vec<_>>().iter());
        let (lo, hi) = (self.cell_of(pb.lo - DVec3::splat(e)), self.cell_of(pb.hi + DVec3::splat(e)));
        let axis = |a: usize| -> DVec3 {
            let mut v = DVec3::ZERO;
            v[a] = 1.0;
            v
        };
        for ci in lo[i]..=hi[i] {
            let x0 = self.bounds.lo[i] + ci as f64 * self.cell[i];
            let col = util::clip_polygon(poly, &Plane { n: axis(i), d: x0 + self.cell[i] }, e);
            let col = util::clip_polygon(&col, &Plane { n: -axis(i), d: -x0 }, e);
            if col.is_empty() {
                continue;
            }
            for cj in lo[j]..=hi[j] {
                let y0 = self.bounds.lo[j] + cj as f64 * self.cell[j];
                let cell = util::clip_polygon(&col, &Plane { n: axis(j), d: y0 + self.cell[j] }, e);
                let cell = util::clip_polygon(&cell, &Plane { n: -axis(j), d: -y0 }, e);
                if cell.is_empty() {
                    continue;
                }
                let (mut zl, mut zh) = (f64::INFINITY, f64::NEG_INFINITY);
                for p in &cell {
                    zl = zl.min(p[k]);
                    zh = zh.max(p[k]);
                }
                let mut c = [0usize; 3];
                c[i] = ci;
                c[j] = cj;
                let mut pl = DVec3::ZERO;
                pl[k] = zl - e;
                let mut ph = DVec3::ZERO;
                ph[k] = zh + e;
                let (kl, kh) = (
                    self.cell_of(self.bounds.lo.with_element(k, pl[k]))[k],
                    self.cell_of(self.bounds.lo.with_element(k, ph[k]))[k],
                );
                for ck in kl..=kh {
                    c[k] = ck;
                    self.emit(c, scratch, out, stats);
                }
            }
        }
    }
}

trait WithElement {
    fn with_element(self, k: usize, v: f64) -> Self;
}
impl WithElement for DVec3 {
    fn with_element(mut self, k: usize, v: f64) -> DVec3 {
        self[k] = v;
        self
    }
}

impl Accelerator for VoxelGrid {
    fn validate(&self, tris: &[[DVec3; 3]]) -> Result<(), InvalidStructure> {
        check_count(self, tris)?;
        self.invariants(tris).map_err(|detail| InvalidStructure { structure: self.name(), detail })
    }
    fn faces(&self) -> usize {
        self.nfaces
    }
    fn name(&self) -> &'static str {
        "voxel"
    }
    fn params(&self) -> String {
        self.params.to_string()
    }
    fn memory_bytes(&self) -> usize {
        std::mem::size_of::<Self>() + self.start.len() * 4 + self.faces.len() * 4
    }
    fn query_wedge(&self, q: &WedgeQuery, scratch: &mut Scratch, out: &mut Vec<u32>, stats: &mut QueryStats) {
        scratch.begin(self.nfaces);
        for poly in util::wedge_polygons(q, &self.bounds, self.eps) {
            self.scan(&poly, q.plane.n, scratch, out, stats);
        }
    }
    fn query_volume(&self, v: &ConvexVolume, scratch: &mut Scratch, out: &mut Vec<u32>, stats: &mut QueryStats) {
        // Column by column along z: a point of the volume in the column
        // [x0, x0 + cx] × [y0, y0 + cy] satisfies, for every plane,
        // n.z·z ≤ d − min over the rectangle of (n.x·x + n.y·y), so it lies in
        // [zl, zh]; planes with n.z = 0 keep or drop the whole column. Every
        // bound is widened by the margin, so every cell the volume meets is kept.
        scratch.begin(self.nfaces);
        let r = self.params.resolution;
        let e = self.eps;
        let (lo, cell) = (self.bounds.lo, self.cell);
        for y in 0..r {
            let y0 = lo.y + y as f64 * cell.y;
            'column: for x in 0..r {
                let x0 = lo.x + x as f64 * cell.x;
                let (mut zl, mut zh) = (f64::NEG_INFINITY, f64::INFINITY);
                for p in &v.planes {
                    let n = p.n;
                    // The smallest n.x·x + n.y·y over the column's rectangle.
                    let m = n.x * if n.x >= 0.0 { x0 } else { x0 + cell.x }
                        + n.y * if n.y >= 0.0 { y0 } else { y0 + cell.y };
                    let room = p.d + e - m;
                    if n.z > 0.0 {
                        zh = zh.min(room / n.z);
                    } else if n.z < 0.0 {
                        zl = zl.max(room / n.z);
                    } else if room < 0.0 {
                        continue 'column;
                    }
                    if zl > zh + 2.0 * e {
                        continue 'column;
                    }
                }
                // Cells whose [z0, z0 + cell.z] meets [zl, zh] (widened).
                let k0 = self.cell_of(DVec3::new(lo.x, lo.y, zl - e - cell.z))[2];
                let k1 = self.cell_of(DVec3::new(lo.x, lo.y, zh + e))[2];
                for z in k0..=k1 {
                    let z0 = lo.z + z as f64 * cell.z;
                    if z0 <= zh + e && z0 + cell.z >= zl - e {
                        self.emit([x, y, z], scratch, out, stats);
                    }
                }
            }
        }
    }
}
