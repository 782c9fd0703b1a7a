//! `cargo xtask scenes [--check]`: the generated scenes, written deterministically.
//!
//! * `interior`: the paper's test scene in spirit — a tiled room with a square
//!   ceiling light, furnished (tables, chairs, shelves, cabinets) and
//!   "polluted" with clutter, about 5,000 triangles. Every coordinate is a
//!   multiple of 2⁻¹² (objects are rotated about the vertical axis and their
//!   footprints quantised, which keeps every face exactly planar), so power-of-
//!   two scales and translations by multiples of 2⁻¹² are exact in floating point.
//! * `general`: boxes and tetrahedra under random 3D rotations floating over a
//!   floor, under a tilted triangular light: a scene in general position, for
//!   the rotation and scale invariance tests.
//! * `tetra`: irregular tetrahedra over a floor triangle under a tilted
//!   triangular light, in strict general position (no parallel edges, no
//!   coplanar faces): rounding cannot create or break a tie, so every count
//!   must survive any rotation and scale.

use crate::rng::Rng;
use glam::DVec3;
use std::fmt::Write as _;
use std::path::Path;

const Q: f64 = 4096.0; // quantisation: multiples of 2^-12

fn q(x: f64) -> f64 {
    (x * Q).round() / Q
}

/// An OBJ being assembled: vertices and named objects.
#[derive(Default)]
pub struct ObjBuilder {
    quantise: bool,
    verts: Vec<DVec3>,
    objects: Vec<(String, Vec<[usize; 3]>)>,
}

impl ObjBuilder {
    fn v(&mut self, p: DVec3) -> usize {
        let p = if self.quantise { DVec3::new(q(p.x), q(p.y), q(p.z)) } else { p };
        self.verts.push(p);
        self.verts.len() - 1
    }
    fn object(&mut self, name: &str) {
        self.objects.push((name.to_string(), Vec::new()));
    }
    fn tri(&mut self, a: usize, b: usize, c: usize) {
        self.objects.last_mut().expect("an object is open").1.push([a, b, c]);
    }
    /// A triangle of new vertices `p` (added in order), wound so that its
    /// front faces along `dir` (the light: downwards; a floor: upwards).
    fn tri_towards(&mut self, p: [DVec3; 3], dir: DVec3) {
        let i = p.map(|x| self.v(x));
        if (p[1] - p[0]).cross(p[2] - p[0]).dot(dir) > 0.0 {
            self.tri(i[0], i[1], i[2]);
        } else {
            self.tri(i[0], i[2], i[1]);
        }
    }
    /// A tetrahedron of new vertices `p` (added in order), faces outwards.
    fn tetrahedron(&mut self, p: [DVec3; 4]) {
        let i = p.map(|x| self.v(x));
        for (x, y, z, w) in [(0, 1, 2, 3), (0, 3, 1, 2), (0, 2, 3, 1), (1, 3, 2, 0)] {
            let v = |k: usize| self.verts[i[k]];
            let n = (v(y) - v(x)).cross(v(z) - v(x));
            if n.dot(v(w) - v(x)) < 0.0 {
                self.tri(i[x], i[y], i[z]);
            } else {
                self.tri(i[x], i[z], i[y]);
            }
        }
    }
    /// A quad `a b c d` (counter-clockwise seen from its front).
    fn quad(&mut self, a: usize, b: usize, c: usize, d: usize) {
        self.tri(a, b, c);
        self.tri(a, c, d);
    }
    /// A prism over a convex counter-clockwise (seen from above) footprint, from y0 to y1, faces outwards.
    fn prism(&mut self, foot: &[(f64, f64)], y0: f64, y1: f64) {
        let bot: Vec<usize> = foot.iter().map(|&(x, z)| self.v(DVec3::new(x, y0, z))).collect();
        let top: Vec<usize> = foot.iter().map(|&(x, z)| self.v(DVec3::new(x, y1, z))).collect();
        let n = foot.len();
        // Footprint counter-clockwise seen from above (+y) means clockwise in (x, z).
        for i in 1..n - 1 {
            self.tri(top[0], top[i + 1], top[i]);
            self.tri(bot[0], bot[i], bot[i + 1]);
        }
        for i in 0..n {
            let j = (i + 1) % n;
            self.quad(bot[i], top[i], top[j], bot[j]);
        }
    }
    /// A pyramid over a footprint with apex above its centre.
    fn pyramid(&mut self, foot: &[(f64, f64)], y0: f64, apex: DVec3) {
        let bot: Vec<usize> = foot.iter().map(|&(x, z)| self.v(DVec3::new(x, y0, z))).collect();
        let a = self.v(apex);
        let n = foot.len();
        for i in 1..n - 1 {
            self.tri(bot[0], bot[i], bot[i + 1]);
        }
        for i in 0..n {
            self.tri(bot[i], a, bot[(i + 1) % n]);
        }
    }
    /// The OBJ text.
    pub fn to_obj(&self, header: &str) -> String {
        let mut s = String::new();
        for line in header.lines() {
            let _ = writeln!(s, "# {line}");
        }
        for p in &self.verts {
            let _ = writeln!(s, "v {} {} {}", p.x, p.y, p.z);
        }
        for (name, tris) in &self.objects {
            if tris.is_empty() {
                continue;
            }
            let _ = writeln!(s, "o {name}");
            for t in tris {
                let _ = writeln!(s, "f {} {} {}", t[0] + 1, t[1] + 1, t[2] + 1);
            }
        }
        s
    }
    /// Triangle count.
    pub fn triangles(&self) -> usize {
        self.objects.iter().map(|o| o.1.len()).sum()
    }
}

/// A rectangle footprint of half-sizes (hx, hz), rotated by `angle` about the
/// vertical, centred at (cx, cz), corners quantised; counter-clockwise from above.
fn rect(cx: f64, cz: f64, hx: f64, hz: f64, angle: f64) -> Vec<(f64, f64)> {
    let (s, c) = angle.sin_cos();
    [(-hx, -hz), (hx, -hz), (hx, hz), (-hx, hz)]
        .iter()
        .map(|&(x, z)| (q(cx + c * x - s * z), q(cz + s * x + c * z)))
        .collect()
}

fn local(cx: f64, cz: f64, angle: f64, x: f64, z: f64) -> (f64, f64) {
    let (s, c) = angle.sin_cos();
    (cx + c * x - s * z, cz + s * x + c * z)
}

/// A tiled wall / floor: an nu × nv grid of quads from `o` along `du`, `dv`.
fn grid(b: &mut ObjBuilder, o: DVec3, du: DVec3, dv: DVec3, nu: usize, nv: usize) {
    grid_with_holes(b, o, du, dv, nu, nv, |_, _| false);
}

/// [`grid`] without the cells `(i, j)` for which `hole` holds (doors,
/// skylights): the cells around a hole keep their shared vertices.
fn grid_with_holes(
    b: &mut ObjBuilder,
    o: DVec3,
    du: DVec3,
    dv: DVec3,
    nu: usize,
    nv: usize,
    hole: impl Fn(usize, usize) -> bool,
) {
    let mut ids = vec![vec![0usize; nv + 1]; nu + 1];
    for (i, row) in ids.iter_mut().enumerate() {
        for (j, id) in row.iter_mut().enumerate() {
            *id = b.v(o + du * (i as f64 / nu as f64) + dv * (j as f64 / nv as f64));
        }
    }
    for i in 0..nu {
        for j in 0..nv {
            if !hole(i, j) {
                b.quad(ids[i][j], ids[i + 1][j], ids[i + 1][j + 1], ids[i][j + 1]);
            }
        }
    }
}

/// The interior's room size (x, z, height), metres.
const ROOM: (f64, f64, f64) = (12.0, 9.0, 3.0);

/// The interior scene (seeded, deterministic).
pub fn interior(seed: u64) -> ObjBuilder {
    let mut rng = Rng::new(seed);
    let mut b = ObjBuilder { quantise: true, ..ObjBuilder::default() };
    let (w, d, h) = ROOM;
    // Light: 1 x 1 square just below the ceiling, emitting downwards.
    b.object("light");
    let l: Vec<usize> = [(5.5, 4.0), (6.5, 4.0), (6.5, 5.0), (5.5, 5.0)]
        .iter()
        .map(|&(x, z)| b.v(DVec3::new(x, h - 0.0625, z)))
        .collect();
    b.quad(l[0], l[1], l[2], l[3]);
    // Room, faces pointing inwards.
    b.object("floor");
    grid(&mut b, DVec3::ZERO, DVec3::new(0.0, 0.0, d), DVec3::new(w, 0.0, 0.0), 9, 12);
    b.object("ceiling");
    grid(&mut b, DVec3::new(0.0, h, 0.0), DVec3::new(w, 0.0, 0.0), DVec3::new(0.0, 0.0, d), 12, 9);
    b.object("walls");
    grid(&mut b, DVec3::ZERO, DVec3::new(w, 0.0, 0.0), DVec3::new(0.0, h, 0.0), 12, 3);
    grid(&mut b, DVec3::new(w, 0.0, d), DVec3::new(-w, 0.0, 0.0), DVec3::new(0.0, h, 0.0), 12, 3);
    grid(&mut b, DVec3::new(0.0, 0.0, d), DVec3::new(0.0, 0.0, -d), DVec3::new(0.0, h, 0.0), 9, 3);
    grid(&mut b, DVec3::new(w, 0.0, 0.0), DVec3::new(0.0, 0.0, d), DVec3::new(0.0, h, 0.0), 9, 3);
    furnish(&mut b, &mut rng, (0.0, 0.0), "", 5200);
    b
}

/// Furniture (tables, chairs, shelves, cabinets) and clutter in the `w × d`
/// room of [`ROOM`] with its corner at `(ox, oz)`, objects named with
/// `prefix`, clutter added until the builder holds `until` triangles.
fn furnish(b: &mut ObjBuilder, rng: &mut Rng, (ox, oz): (f64, f64), prefix: &str, until: usize) {
    let (w, d, _) = ROOM;
    // Furniture footprints as circles that must not overlap.
    let mut placed: Vec<(f64, f64, f64)> = Vec::new();
    let mut place = |rng: &mut Rng, r: f64| -> Option<(f64, f64, f64)> {
        for _ in 0..200 {
            let (x, z) = (rng.range(ox + r + 0.1, ox + w - r - 0.1), rng.range(oz + r + 0.1, oz + d - r - 0.1));
            if placed.iter().all(|&(px, pz, pr)| (px - x).hypot(pz - z) > pr + r + 0.05) {
                placed.push((x, z, r));
                return Some((x, z, rng.range(0.0, std::f64::consts::TAU)));
            }
        }
        None
    };
    let mut tops: Vec<(f64, f64, f64, f64, f64, f64)> = Vec::new(); // (cx, cz, hx, hz, angle, y)
    for t in 0..6 {
        let Some((cx, cz, a)) = place(rng, 0.95) else { continue };
        b.object(&format!("{prefix}table{t}"));
        let (hx, hz, ht) = (0.8, 0.45, 0.75);
        b.prism(&rect(cx, cz, hx, hz, a), ht - 0.0625, ht);
        for (sx, sz) in [(-1.0, -1.0), (-1.0, 1.0), (1.0, 1.0), (1.0, -1.0)] {
            let (lx, lz) = local(cx, cz, a, sx * (hx - 0.1), sz * (hz - 0.1));
            b.prism(&rect(lx, lz, 0.03125, 0.03125, a), 0.0, ht - 0.0625);
        }
        tops.push((cx, cz, hx, hz, a, ht));
    }
    for c in 0..16 {
        let Some((cx, cz, a)) = place(rng, 0.36) else { continue };
        b.object(&format!("{prefix}chair{c}"));
        let (hs, hy) = (0.225, 0.45);
        b.prism(&rect(cx, cz, hs, hs, a), hy - 0.046875, hy);
        for (sx, sz) in [(-1.0, -1.0), (-1.0, 1.0), (1.0, 1.0), (1.0, -1.0)] {
            let (lx, lz) = local(cx, cz, a, sx * (hs - 0.03), sz * (hs - 0.03));
            b.prism(&rect(lx, lz, 0.0234375, 0.0234375, a), 0.0, hy - 0.046875);
        }
        let (bx, bz) = local(cx, cz, a, 0.0, hs - 0.02);
        b.prism(&rect(bx, bz, hs, 0.02, a), hy, hy + 0.5);
    }
    for s in 0..5 {
        let Some((cx, cz, a)) = place(rng, 0.65) else { continue };
        b.object(&format!("{prefix}shelf{s}"));
        let (hx, hz, ht) = (0.6, 0.2, 1.8);
        for sx in [-1.0, 1.0] {
            let (lx, lz) = local(cx, cz, a, sx * (hx - 0.02), 0.0);
            b.prism(&rect(lx, lz, 0.02, hz, a), 0.0, ht);
        }
        let (bx, bz) = local(cx, cz, a, 0.0, hz - 0.01);
        b.prism(&rect(bx, bz, hx - 0.04, 0.01, a), 0.0, ht);
        for k in 0..4 {
            let y = 0.1 + 0.55 * k as f64;
            b.prism(&rect(cx, cz, hx - 0.04, hz - 0.02, a), q(y), q(y + 0.03));
            tops.push((cx, cz, hx - 0.1, hz - 0.06, a, q(y + 0.03)));
        }
    }
    for k in 0..6 {
        let Some((cx, cz, a)) = place(rng, 0.5) else { continue };
        b.object(&format!("{prefix}cabinet{k}"));
        b.prism(&rect(cx, cz, 0.4, 0.25, a), 0.0, q(rng.range(0.6, 1.2)));
    }
    // Clutter on the tops (tables and shelf boards) and on the free floor.
    b.object(&format!("{prefix}clutter"));
    let mut n = 0;
    while b.triangles() < until && n < 4000 {
        n += 1;
        let (cx, cz, hx, hz, a, y) = if rng.unit() < 0.8 && !tops.is_empty() {
            tops[rng.below(tops.len())]
        } else {
            let Some((x, z, a)) = place(rng, 0.2) else { continue };
            (x, z, 0.0, 0.0, a, 0.0)
        };
        let s = rng.range(0.03, 0.09);
        let (ox, oz) =
            (rng.range(-(hx - s).max(0.0), (hx - s).max(0.0)), rng.range(-(hz - s).max(0.0), (hz - s).max(0.0)));
        let (px, pz) = local(cx, cz, a, ox, oz);
        let ang = rng.range(0.0, std::f64::consts::TAU);
        let foot = rect(px, pz, s, s * rng.range(0.5, 1.0), ang);
        let top = q(y + rng.range(0.05, 0.3));
        if rng.unit() < 0.7 {
            b.prism(&foot, y, top);
        } else {
            b.pyramid(&foot, y, DVec3::new(q(px), top, q(pz)));
        }
    }
}

/// Rooms of the building along x and z.
pub const BUILDING_ROOMS: (usize, usize) = (8, 6);

/// The building (seeded, deterministic): [`BUILDING_ROOMS`] rooms of the
/// interior's kind side by side, each furnished like it (about 5,240
/// triangles a room), a door (1 × 2 m) in every wall between two rooms,
/// a 2 × 1 m skylight in every ceiling, and one quad light over the whole
/// roof, 2 m above it, emitting downwards: light reaches each room through
/// its skylight, and the rooms see into each other through the doors. Walls
/// between rooms are single sheets (one grid, facing one way); coordinates
/// are multiples of 2⁻¹² as in the interior.
pub fn building(seed: u64) -> ObjBuilder {
    let mut rng = Rng::new(seed);
    let mut b = ObjBuilder { quantise: true, ..ObjBuilder::default() };
    let (w, d, h) = ROOM;
    let (nx, nz) = BUILDING_ROOMS;
    let (bw, bd) = (w * nx as f64, d * nz as f64);
    b.object("light");
    let l: Vec<usize> =
        [(0.0, 0.0), (bw, 0.0), (bw, bd), (0.0, bd)].iter().map(|&(x, z)| b.v(DVec3::new(x, h + 2.0, z))).collect();
    b.quad(l[0], l[1], l[2], l[3]);
    // Doors: cells 0 and 1 (the lower 2 m) of the wall column in the middle
    // of each shared wall.
    let door = |mid: usize| move |i: usize, j: usize| i == mid && j < 2;
    for ix in 0..nx {
        for iz in 0..nz {
            let o = DVec3::new(w * ix as f64, 0.0, d * iz as f64);
            let start = b.triangles();
            b.object(&format!("room{ix}_{iz}_floor"));
            grid(&mut b, o, DVec3::new(0.0, 0.0, d), DVec3::new(w, 0.0, 0.0), 9, 12);
            b.object(&format!("room{ix}_{iz}_ceiling"));
            let skylight = |i: usize, j: usize| (5..7).contains(&i) && j == 4;
            grid_with_holes(
                &mut b,
                o + DVec3::new(0.0, h, 0.0),
                DVec3::new(w, 0.0, 0.0),
                DVec3::new(0.0, 0.0, d),
                12,
                9,
                skylight,
            );
            b.object(&format!("room{ix}_{iz}_walls"));
            // The wall at low z (outer when iz = 0, else shared with the room
            // before, which does not build it) and at low x likewise; the
            // outer walls at high x and z.
            let up = DVec3::new(0.0, h, 0.0);
            if iz == 0 {
                grid(&mut b, o, DVec3::new(w, 0.0, 0.0), up, 12, 3);
            } else {
                grid_with_holes(&mut b, o, DVec3::new(w, 0.0, 0.0), up, 12, 3, door(6));
            }
            if ix == 0 {
                grid(&mut b, o + DVec3::new(0.0, 0.0, d), DVec3::new(0.0, 0.0, -d), up, 9, 3);
            } else {
                grid_with_holes(&mut b, o + DVec3::new(0.0, 0.0, d), DVec3::new(0.0, 0.0, -d), up, 9, 3, door(4));
            }
            if iz + 1 == nz {
                grid(&mut b, o + DVec3::new(w, 0.0, d), DVec3::new(-w, 0.0, 0.0), up, 12, 3);
            }
            if ix + 1 == nx {
                grid(&mut b, o + DVec3::new(w, 0.0, 0.0), DVec3::new(0.0, 0.0, d), up, 9, 3);
            }
            furnish(&mut b, &mut rng, (o.x, o.z), &format!("room{ix}_{iz}_"), start + 5240);
        }
    }
    b
}

/// The dense-boxes scene (seeded, deterministic): about 40,000 triangles of
/// small axis-aligned boxes (3,300 of them, 5 – 30 cm), each in its own
/// cell of a 15 × 15 × 15 lattice of 40 cm cells (some cells empty), over a
/// floor, under a 2 × 2 m quad light above the lattice's centre: a
/// clutter-dense model of the kind test suites ship, with many parallel
/// edges and coplanar faces.
pub fn dense_boxes(seed: u64) -> ObjBuilder {
    dense_boxes_of(seed, 15, 1.0)
}

/// [`dense_boxes`] on an `n × n × n` lattice under a quad light of half
/// width `h` (the committed `dense_small` scene: `n = 4`, `h = 0.5`, about
/// 750 triangles with the same parallel edges and coplanar faces, small
/// enough for the test suite).
pub fn dense_boxes_of(seed: u64, n: usize, h: f64) -> ObjBuilder {
    let mut rng = Rng::new(seed);
    let mut b = ObjBuilder { quantise: true, ..ObjBuilder::default() };
    let cell = 0.4;
    let side = n as f64 * cell;
    let top = 0.5 + side;
    b.object("light");
    let c = side / 2.0;
    let l: Vec<usize> = [(c - h, c - h), (c + h, c - h), (c + h, c + h), (c - h, c + h)]
        .iter()
        .map(|&(x, z)| b.v(DVec3::new(x, top + 1.0, z)))
        .collect();
    b.quad(l[0], l[1], l[2], l[3]);
    b.object("floor");
    let f: Vec<usize> = [(-1.0, -1.0), (-1.0, side + 1.0), (side + 1.0, side + 1.0), (side + 1.0, -1.0)]
        .iter()
        .map(|&(x, z)| b.v(DVec3::new(x, 0.0, z)))
        .collect();
    b.quad(f[0], f[1], f[2], f[3]);
    b.object("boxes");
    for ix in 0..n {
        for iy in 0..n {
            for iz in 0..n {
                if rng.unit() < 0.02 {
                    continue;
                }
                let half = [rng.range(0.025, 0.15), rng.range(0.025, 0.15), rng.range(0.025, 0.15)];
                let lo = DVec3::new(ix as f64 * cell, 0.5 + iy as f64 * cell, iz as f64 * cell);
                let centre = lo
                    + DVec3::new(
                        rng.range(half[0], cell - half[0]),
                        rng.range(half[1], cell - half[1]),
                        rng.range(half[2], cell - half[2]),
                    );
                let foot = rect(centre.x, centre.z, half[0], half[2], 0.0);
                b.prism(&foot, q(centre.y - half[1]), q(centre.y + half[1]));
            }
        }
    }
    b
}

fn rotation(rng: &mut Rng) -> glam::DQuat {
    let (u1, u2, u3) = (rng.unit(), rng.unit(), rng.unit());
    let (a, b) = ((1.0 - u1).sqrt(), u1.sqrt());
    let t = std::f64::consts::TAU;
    glam::DQuat::from_xyzw(a * (t * u2).sin(), a * (t * u2).cos(), b * (t * u3).sin(), b * (t * u3).cos()).normalize()
}

/// The vertices of a regular tetrahedron inscribed in the cube [-1, 1]³.
const REGULAR_TETRAHEDRON: [DVec3; 4] =
    [DVec3::new(1.0, 1.0, 1.0), DVec3::new(1.0, -1.0, -1.0), DVec3::new(-1.0, 1.0, -1.0), DVec3::new(-1.0, -1.0, 1.0)];

/// The general-position scene (seeded, deterministic).
pub fn general(seed: u64) -> ObjBuilder {
    let mut rng = Rng::new(seed);
    let mut b = ObjBuilder::default();
    b.object("light");
    // Emit downwards: the counter-clockwise normal must point to -y.
    b.tri_towards([DVec3::new(0.1, 6.03, -0.2), DVec3::new(1.07, 5.91, 0.13), DVec3::new(0.31, 6.11, 0.97)], -DVec3::Y);
    b.object("floor");
    let f: Vec<usize> = [(-8.3, -7.9), (-8.1, 8.7), (9.2, 8.2), (8.9, -8.4)]
        .iter()
        .map(|&(x, z)| b.v(DVec3::new(x, 0.013 * x - 0.007 * z, z)))
        .collect();
    b.quad(f[0], f[1], f[2], f[3]);
    for k in 0..30 {
        b.object(&format!("obj{k}"));
        let c = DVec3::new(rng.range(-5.0, 5.0), rng.range(0.6, 4.0), rng.range(-5.0, 5.0));
        let r = rotation(&mut rng);
        let s = rng.range(0.2, 0.6);
        if k % 3 == 2 {
            b.tetrahedron(REGULAR_TETRAHEDRON.map(|v| c + r * (v * s)));
        } else {
            let e = DVec3::new(s, s * rng.range(0.3, 1.0), s * rng.range(0.3, 1.0));
            let mut id = [[[0usize; 2]; 2]; 2];
            for (i, x) in [-1.0, 1.0].iter().enumerate() {
                for (j, y) in [-1.0, 1.0].iter().enumerate() {
                    for (k2, z) in [-1.0, 1.0].iter().enumerate() {
                        id[i][j][k2] = b.v(c + r * (DVec3::new(*x, *y, *z) * e));
                    }
                }
            }
            let quads = [
                [id[1][0][0], id[1][1][0], id[1][1][1], id[1][0][1]],
                [id[0][0][0], id[0][0][1], id[0][1][1], id[0][1][0]],
                [id[0][1][0], id[0][1][1], id[1][1][1], id[1][1][0]],
                [id[0][0][0], id[1][0][0], id[1][0][1], id[0][0][1]],
                [id[0][0][1], id[1][0][1], id[1][1][1], id[0][1][1]],
                [id[0][0][0], id[0][1][0], id[1][1][0], id[1][0][0]],
            ];
            for qd in quads {
                b.quad(qd[0], qd[1], qd[2], qd[3]);
            }
        }
    }
    b
}

/// The strict general-position scene (seeded, deterministic): irregular
/// tetrahedra only (each vertex jittered off a randomly rotated regular one),
/// one floor triangle and a tilted triangular light — no two edges parallel,
/// no two faces coplanar, no four vertices coplanar except a face's own three
/// and none on another's plane, so rounding can neither create nor break a tie
/// (the `general` scene has boxes: parallel edges and split quads).
pub fn tetra(seed: u64) -> ObjBuilder {
    let mut rng = Rng::new(seed);
    let mut b = ObjBuilder::default();
    b.object("light");
    b.tri_towards(
        [DVec3::new(0.23, 7.03, -0.41), DVec3::new(1.31, 6.87, 0.07), DVec3::new(0.52, 7.11, 1.13)],
        -DVec3::Y,
    );
    b.object("floor");
    b.tri_towards(
        [DVec3::new(-14.1, 0.031, -9.7), DVec3::new(13.3, -0.052, -10.9), DVec3::new(0.7, 0.017, 15.2)],
        DVec3::Y,
    );
    // Bounding spheres kept apart: the solids do not intersect.
    let mut placed: Vec<(DVec3, f64)> = Vec::new();
    let mut attempts = 0;
    while placed.len() < 36 {
        attempts += 1;
        assert!(attempts < 100_000, "cannot place the tetrahedra");
        let c = DVec3::new(rng.range(-4.5, 4.5), rng.range(0.8, 5.8), rng.range(-4.5, 4.5));
        let s = rng.range(0.25, 0.5);
        // (Every jittered vertex lies within 1.4 √3 s of the centre.)
        let radius = 1.4 * 3f64.sqrt() * s;
        if placed.iter().any(|&(d, r)| (c - d).length() < radius + r + 0.05) {
            continue;
        }
        placed.push((c, radius));
        b.object(&format!("tet{}", placed.len() - 1));
        let r = rotation(&mut rng);
        let p = REGULAR_TETRAHEDRON.map(|v| {
            let jitter = DVec3::new(rng.range(-0.4, 0.4), rng.range(-0.4, 0.4), rng.range(-0.4, 0.4));
            c + r * ((v + jitter) * s)
        });
        b.tetrahedron(p);
    }
    b
}

/// The generated files: (path relative to the repository, contents).
pub fn generated() -> Vec<(&'static str, String)> {
    let i = interior(0x5EED_0001);
    let g = general(0x5EED_0002);
    let t = tetra(0x5EED_0003);
    let d = dense_boxes_of(0x5EED_0006, 4, 0.5);
    vec![
        (
            "scenes/interior.obj",
            i.to_obj(&format!(
                "penumbra generated scene `interior` (cargo xtask scenes; seed 0x5EED0001): {} triangles.\nA tiled 12 x 9 x 3 room, furniture and clutter; every coordinate is a multiple of 2^-12.",
                i.triangles()
            )),
        ),
        (
            "scenes/general.obj",
            g.to_obj(&format!(
                "penumbra generated scene `general` (cargo xtask scenes; seed 0x5EED0002): {} triangles.\nRandomly rotated boxes and tetrahedra over a tilted floor, in general position.",
                g.triangles()
            )),
        ),
        (
            "scenes/tetra.obj",
            t.to_obj(&format!(
                "penumbra generated scene `tetra` (cargo xtask scenes; seed 0x5EED0003): {} triangles.\nIrregular tetrahedra over a floor triangle under a tilted triangular light, in strict general position.",
                t.triangles()
            )),
        ),
        (
            "scenes/dense_small.obj",
            d.to_obj(&format!(
                "penumbra generated scene `dense_small` (cargo xtask scenes; seed 0x5EED0006): {} triangles.\nSmall axis-aligned boxes on a 4 x 4 x 4 lattice over a floor, under a 1 x 1 quad light: dense_boxes in small.",
                d.triangles()
            )),
        ),
    ]
}

/// The large generated scenes, not committed (too large): (path relative to
/// the repository, contents, the FNV-1a digest of the contents). Each is
/// written by `cargo xtask scenes`; the digest, recorded here, is what
/// `--check` verifies, so a change of generator must come with its new
/// digest and every machine regenerates the same bytes.
pub fn generated_large() -> Vec<(&'static str, String, u64)> {
    let b = building(0x5EED_0004);
    let d = dense_boxes(0x5EED_0005);
    let (nx, nz) = BUILDING_ROOMS;
    vec![
        (
            "scenes/building.obj",
            b.to_obj(&format!(
                "penumbra generated scene `building` (cargo xtask scenes; seed 0x5EED0004): {} triangles.\n{nx} x {nz} furnished rooms of the interior's kind with doors between them and a skylight each, under one quad light over the roof; every coordinate is a multiple of 2^-12.",
                b.triangles()
            )),
            BUILDING_DIGEST,
        ),
        (
            "scenes/dense_boxes.obj",
            d.to_obj(&format!(
                "penumbra generated scene `dense_boxes` (cargo xtask scenes; seed 0x5EED0005): {} triangles.\nSmall axis-aligned boxes on a 15 x 15 x 15 lattice over a floor, under a 2 x 2 quad light.",
                d.triangles()
            )),
            DENSE_BOXES_DIGEST,
        ),
    ]
}

/// [`generated_large`]'s digest of `scenes/building.obj`.
const BUILDING_DIGEST: u64 = 0xc77a_e8d0_c2b2_f0b6;
/// [`generated_large`]'s digest of `scenes/dense_boxes.obj`.
const DENSE_BOXES_DIGEST: u64 = 0x78d0_dc9d_a66f_c237;

/// FNV-1a, 64 bits.
pub fn digest(text: &str) -> u64 {
    text.bytes().fold(0xcbf2_9ce4_8422_2325, |h, b| (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3))
}

/// Writes the generated scenes under `root`, or with `check` verifies that the
/// committed ones are current and that the large ones regenerate to their
/// recorded digests (and, where written, are current too). Returns the stale
/// files.
pub fn run(root: &Path, check: bool) -> std::io::Result<Vec<String>> {
    let mut stale = Vec::new();
    let large = generated_large().into_iter().map(|(rel, text, d)| (rel, text, Some(d)));
    for (rel, text, want) in generated().into_iter().map(|(rel, text)| (rel, text, None)).chain(large) {
        let path = root.join(rel);
        let on_disk = std::fs::read_to_string(&path).ok();
        if let Some(want) = want {
            let got = digest(&text);
            if got != want {
                stale.push(format!("{rel} (generated digest {got:#018x}, recorded {want:#018x})"));
                if !check {
                    std::fs::write(&path, &text)?;
                }
                continue;
            }
            // (Not written yet: regenerated when asked for, nothing stale.)
            if check && on_disk.is_none() {
                continue;
            }
        }
        if on_disk.as_deref() != Some(text.as_str()) {
            stale.push(rel.to_string());
            if !check {
                std::fs::write(&path, &text)?;
            }
        }
    }
    Ok(stale)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn committed_scenes_are_current() {
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).parent().unwrap();
        let stale = run(root, true).unwrap();
        assert!(stale.is_empty(), "run `cargo xtask scenes`: stale {stale:?}");
    }

    fn signed_volume(b: &ObjBuilder, name_prefix: &str) -> f64 {
        b.objects
            .iter()
            .filter(|o| o.0.starts_with(name_prefix))
            .flat_map(|o| o.1.iter())
            .map(|t| b.verts[t[0]].dot(b.verts[t[1]].cross(b.verts[t[2]])) / 6.0)
            .sum()
    }

    #[test]
    fn solids_face_outwards_and_room_inwards() {
        let i = interior(0x5EED_0001);
        for o in &i.objects {
            if ["table", "chair", "shelf", "cabinet", "clutter"].iter().any(|p| o.0.starts_with(p)) {
                assert!(signed_volume(&i, &o.0) > 0.0, "{} faces inwards", o.0);
            }
        }
        let room: f64 = ["floor", "ceiling", "walls"].iter().map(|p| signed_volume(&i, p)).sum();
        assert!(room < 0.0, "the room must face inwards");
        let g = general(0x5EED_0002);
        for o in g.objects.iter().filter(|o| o.0.starts_with("obj")) {
            assert!(signed_volume(&g, &o.0) > 0.0, "{} faces inwards", o.0);
        }
        let t = tetra(0x5EED_0003);
        for o in t.objects.iter().filter(|o| o.0.starts_with("tet")) {
            assert!(signed_volume(&t, &o.0) > 0.0, "{} faces inwards", o.0);
        }
    }

    #[test]
    fn large_scenes_are_sized_faced_and_quantised() {
        let b = building(0x5EED_0004);
        assert!((250_000..=260_000).contains(&b.triangles()), "{}", b.triangles());
        let (nx, nz) = BUILDING_ROOMS;
        let rooms = b.objects.iter().filter(|o| o.0.ends_with("_floor")).count();
        assert_eq!(rooms, nx * nz);
        for o in b
            .objects
            .iter()
            .filter(|o| ["table", "chair", "shelf", "cabinet", "clutter"].iter().any(|p| o.0.contains(p)))
        {
            assert!(signed_volume(&b, &o.0) > 0.0, "{} faces inwards", o.0);
        }
        // Doors: a shared wall lacks two cells of an outer one (4 triangles).
        let walls = |name: &str| b.objects.iter().find(|o| o.0 == name).unwrap().1.len();
        assert_eq!(walls("room0_0_walls"), 72 + 54);
        assert_eq!(walls("room1_1_walls"), 72 - 4 + 54 - 4);
        let d = dense_boxes(0x5EED_0005);
        assert!((38_000..=41_000).contains(&d.triangles()), "{}", d.triangles());
        assert!(signed_volume(&d, "boxes") > 0.0);
        for p in b.verts.iter().chain(&d.verts) {
            for x in p.to_array() {
                assert_eq!(x * Q, (x * Q).round(), "coordinate {x} not a multiple of 2^-12");
            }
        }
    }

    #[test]
    fn interior_is_quantised_and_sized() {
        let i = interior(0x5EED_0001);
        assert!((4500..=5600).contains(&i.triangles()), "{}", i.triangles());
        for p in &i.verts {
            for x in p.to_array() {
                assert_eq!(x * Q, (x * Q).round(), "coordinate {x} not a multiple of 2^-12");
            }
        }
    }
}
