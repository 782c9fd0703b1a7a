//! Helpers shared by the workspace tests.

use glam::DVec3;
use penumbra::geom::Mode;
use penumbra::propagate::{Config, RunResult, run};
use penumbra::scene::{ClassSpec, Receivers, Scene};
use std::path::PathBuf;

/// `n` property-test cases, times `PENUMBRA_TEST_SCALE` in the long run (`cargo xtask long`).
pub use penumbra::geom::testing::cases;

/// The repository root.
pub fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// Every scene of `scenes/`: the tiny ones (`tiny/NAME.toml`, sorted), then
/// the Cornell box, the general scene, the tetrahedra and the interior.
pub fn every_scene_name() -> Vec<String> {
    let mut names: Vec<String> = std::fs::read_dir(root().join("scenes/tiny"))
        .unwrap()
        .filter_map(|e| e.ok())
        .map(|e| format!("tiny/{}", e.file_name().to_string_lossy()))
        .filter(|n| n.ends_with(".toml"))
        .collect();
    names.sort();
    names.extend(["cornell_box.toml", "general.toml", "tetra.toml", "interior.toml"].map(String::from));
    names
}

/// Loads `scenes/NAME`.
pub fn scene(name: &str) -> Scene {
    penumbra::scene::load(&root().join("scenes").join(name)).unwrap_or_else(|e| panic!("{e}"))
}

/// Runs the `auto` classes with brute force.
pub fn run_brute(s: &Scene, mode: Mode, threads: usize) -> RunResult {
    run_with(s, "brute", mode, threads)
}

/// Runs the `auto` classes with the structure `spec` (as `--accel`).
pub fn run_with(s: &Scene, spec: &str, mode: Mode, threads: usize) -> RunResult {
    run_classes(s, spec, mode, threads, ClassSpec::Auto)
}

/// Runs `classes` with the structure `spec` (as `--accel`).
pub fn run_classes(s: &Scene, spec: &str, mode: Mode, threads: usize, classes: ClassSpec) -> RunResult {
    let tris = s.triangle_positions();
    let a = penumbra::structures::build(spec, &tris).unwrap();
    let cfg = Config { classes, mode, receivers: Receivers::Facing, threads: Some(threads), ..Config::default() };
    run(s, a.as_ref(), &cfg, None).unwrap()
}

/// The named scenes of `scenes/`, with their names.
pub fn named_scenes(names: &[&str]) -> Vec<(String, Scene)> {
    names.iter().map(|n| (n.to_string(), scene(n))).collect()
}

/// (class, events, curves, faces_intersected) of a run.
pub fn counts(r: &RunResult) -> Vec<(String, u64, u64, u64)> {
    r.classes.iter().map(|(c, s)| (c.name().to_string(), s.events, s.curves, s.faces_intersected)).collect()
}

/// Where the ray `o + t d` (t > 0) meets triangle `tri` (Möller–Trumbore).
pub fn ray_hit(o: DVec3, d: DVec3, tri: [DVec3; 3]) -> Option<f64> {
    let (e1, e2) = (tri[1] - tri[0], tri[2] - tri[0]);
    let p = d.cross(e2);
    let det = e1.dot(p);
    if det.abs() < 1e-300 {
        return None;
    }
    let s = o - tri[0];
    let u = s.dot(p) / det;
    let q = s.cross(e1);
    let v = d.dot(q) / det;
    let t = e2.dot(q) / det;
    let eps = 1e-9;
    (u > -eps && v > -eps && u + v < 1.0 + eps && t > 0.0).then_some(t)
}

/// What a cast along a critical line sees.
pub enum Cast {
    /// Something lies strictly between the light and the farthest edge.
    Blocked,
    /// A face not on a generating edge is hit within rounding of one of the
    /// edge points: a near T-junction, which floating-point casting cannot
    /// decide (the library decides it by its own floating-point depth).
    Ambiguous,
    /// Free; the first face hit beyond the farthest edge, if any.
    Free(Option<(f64, u32)>),
}

/// Casts the line from `l` through the farthest feature point. Faces
/// (nearly) containing the line are left out, and so are the faces on the
/// generating edges (`skip`) at the feature points.
pub fn cast(s: &Scene, l: DVec3, pts: &[DVec3; 3], skip: &[u32]) -> Cast {
    let far = pts[2];
    let dir = (far - l).normalize();
    let len = (far - l).length();
    let mut first: Option<(f64, u32)> = None;
    let mut ambiguous = false;
    for f in 0..s.triangles.len() as u32 {
        let tri = s.triangle(f);
        let nf = (tri[1] - tri[0]).cross(tri[2] - tri[0]).normalize();
        if nf.dot(dir).abs() < 1e-6 {
            continue;
        }
        if let Some(t) = ray_hit(l, dir, tri) {
            let rel = t / len;
            let x = l + dir * t;
            let at_feature = pts.iter().any(|&p| (x - p).length() < 1e-7 * len);
            if at_feature {
                ambiguous |= !skip.contains(&f);
                continue;
            }
            if rel < 1.0 - 1e-7 && rel > 1e-7 {
                return Cast::Blocked;
            }
            if rel > 1.0 + 1e-7 && first.is_none_or(|(ft, _)| t < ft) {
                first = Some((t, f));
            }
        }
    }
    if ambiguous { Cast::Ambiguous } else { Cast::Free(first) }
}

/// Asserts that an EEE/EEEn curve on the receiver plane `z = z0` lies on the
/// hyperboloid x² + y² − z² = 1 (51 points of its exact arc, to 1e-9
/// relative) and that its endpoints are on the circle x² + y² = 1 + z0².
pub fn assert_curve_on_hyperboloid(c: &penumbra::propagate::Curve, z0: f64, label: &str) {
    let arc = c.arc.expect("a conic curve keeps its exact form");
    for j in 0..=50 {
        let t = c.u[0] + (c.u[1] - c.u[0]) * j as f64 / 50.0;
        let x = arc.point(t);
        let r2 = x.x * x.x + x.y * x.y;
        assert!((r2 - x.z * x.z - 1.0).abs() <= 1e-9 * (r2 + x.z * x.z), "{label} t {t}: {x}");
        assert!((x.z - z0).abs() <= 1e-12 * z0);
    }
    for p in c.points {
        assert!((p.x * p.x + p.y * p.y - 1.0 - z0 * z0).abs() <= 1e-9 * (1.0 + 2.0 * z0 * z0));
    }
}

/// A critical line: the light point and the points on the edges, the farthest last.
pub type CriticalLine = (DVec3, [DVec3; 3]);

/// A quadric event (EEE, EEEn) as the ray-casting checks see it: its valid
/// parameter intervals, the faces on its generating edges, and its critical
/// line at a parameter computed independently of the library (the light point
/// and the points on the edges, the farthest last), `None` where the line is
/// not valid.
pub struct CastEvent<'a> {
    /// The valid parameter intervals.
    pub intervals: Vec<[f64; 2]>,
    /// Faces on the generating edges (left out of the casts at the edge points).
    pub skip: Vec<u32>,
    /// The critical line at a parameter.
    pub line: Box<dyn Fn(f64) -> Option<CriticalLine> + 'a>,
}

/// What [`check_quadric_curves`] saw.
#[derive(Debug, Default)]
pub struct CastTally {
    /// Curves checked.
    pub checked: usize,
    /// Curves whose face ray casting hits first.
    pub exact: usize,
    /// Curves whose face is hit at the same depth as the first hit (coplanar faces).
    pub ties: usize,
    /// Curves whose middle line passes within rounding of a T-junction.
    pub ambiguous: usize,
    /// Sampled free lines reaching a receiving face (each covered by a curve).
    pub sampled: usize,
}

/// Checks the curves of a quadric class by ray casting. Soundness: the middle
/// critical line of every curve of an event in `events` (`None`: not checked)
/// is valid, free from the light to the farthest edge, and first hits the
/// curve's face (or one at the same depth). Completeness: on `samples` lines
/// of every valid interval, a free line reaching a face that does not face
/// away (`away`) is covered by a curve of its event.
pub fn check_quadric_curves(
    s: &Scene,
    name: &str,
    curves: &[penumbra::propagate::Curve],
    events: &[Option<CastEvent>],
    samples: usize,
    away: &[bool],
) -> CastTally {
    let mut tally = CastTally::default();
    let mut curves_of = vec![Vec::new(); events.len()];
    for c in curves {
        let Some(ev) = &events[c.event as usize] else { continue };
        curves_of[c.event as usize].push(c);
        tally.checked += 1;
        let tm = 0.5 * (c.u[0] + c.u[1]);
        let (l, pts) = (ev.line)(tm).unwrap_or_else(|| panic!("{name}: the middle line of {c:?} is not valid"));
        let (ft, ff) = match cast(s, l, &pts, &ev.skip) {
            Cast::Free(Some(h)) => h,
            Cast::Ambiguous => {
                tally.ambiguous += 1;
                continue;
            }
            _ => panic!("{name}: the middle critical line of {c:?} is blocked or hits nothing"),
        };
        if ff == c.face {
            tally.exact += 1;
        } else {
            let dir = (pts[2] - l).normalize();
            let t_face = ray_hit(l, dir, s.triangle(c.face)).expect("the line hits the curve's face");
            assert!((t_face - ft).abs() < 1e-7 * ft, "{name}: {c:?} is behind face {ff} ({ft} < {t_face})");
            tally.ties += 1;
        }
    }
    for (ei, ev) in events.iter().enumerate() {
        let Some(ev) = ev else { continue };
        let curves = &curves_of[ei];
        for &[t0, t1] in &ev.intervals {
            for k in 0..samples {
                let t = t0 + (t1 - t0) * (k as f64 + 0.5) / samples as f64;
                if curves.iter().any(|c| (c.u[0] - t).abs().min((c.u[1] - t).abs()) < 1e-6) {
                    continue;
                }
                let Some((l, pts)) = (ev.line)(t) else { continue };
                let Cast::Free(Some((_, f))) = cast(s, l, &pts, &ev.skip) else { continue };
                if away[f as usize] {
                    continue;
                }
                tally.sampled += 1;
                assert!(
                    curves.iter().any(|c| c.u[0] <= t && t <= c.u[1]),
                    "{name}: event {ei}: the free critical line at t = {t} reaches face {f}, but no curve covers it: {curves:?}"
                );
            }
        }
    }
    tally
}

/// The triangles of a prism along y over the convex section `xz` (in
/// order around it), each facing away from the prism's centre.
pub fn prism(xz: &[(f64, f64)], y: [f64; 2]) -> Vec<[DVec3; 3]> {
    let v = DVec3::new;
    let n = xz.len() as f64;
    let c = v(xz.iter().map(|p| p.0).sum::<f64>() / n, 0.5 * (y[0] + y[1]), xz.iter().map(|p| p.1).sum::<f64>() / n);
    let out = |t: [DVec3; 3]| if (t[1] - t[0]).cross(t[2] - t[0]).dot(t[0] - c) < 0.0 { [t[0], t[2], t[1]] } else { t };
    let mut tris = Vec::new();
    for k in 0..xz.len() {
        let ((x0, z0), (x1, z1)) = (xz[k], xz[(k + 1) % xz.len()]);
        let (a, b, c2, d) = (v(x0, y[0], z0), v(x1, y[0], z1), v(x1, y[1], z1), v(x0, y[1], z0));
        tris.extend([out([a, b, c2]), out([a, c2, d])]);
    }
    for &yy in &y {
        let p: Vec<DVec3> = xz.iter().map(|&(x, z)| v(x, yy, z)).collect();
        for k in 1..p.len() - 1 {
            tris.push(out([p[0], p[k], p[k + 1]]));
        }
    }
    tris
}

/// The index of the scene edge from `a` to `b` (either way round).
pub fn edge_index(s: &Scene, a: DVec3, b: DVec3) -> u32 {
    (0..s.adjacency.edges.len() as u32)
        .find(|&e| {
            let ed = &s.adjacency.edges[e as usize];
            let [p, q] = [s.vertices[ed.v[0] as usize], s.vertices[ed.v[1] as usize]];
            (p, q) == (a, b) || (p, q) == (b, a)
        })
        .unwrap_or_else(|| panic!("no edge {a} – {b}"))
}
