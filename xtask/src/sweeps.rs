//! What accuracy costs in time: parameter sweeps, the Pareto front, scaling,
//! and their plots (SVG and PNG).

use penumbra::propagate::{Config, Curve, RunResult};
use penumbra::scene::Scene;
use plotters::prelude::*;
use std::borrow::Cow;
use std::fmt::Write as _;
use std::path::Path;

/// One measured configuration.
#[derive(Clone, Debug, serde::Serialize)]
pub struct Point {
    /// Sweep family (voxel resolution, octree leaf size, …).
    pub family: String,
    /// The structure spec.
    pub spec: String,
    /// Predicate mode.
    pub mode: String,
    /// VE + EV tested faces.
    pub tested: u64,
    /// VE + EV seconds.
    pub seconds: f64,
    /// Filter fallbacks.
    pub fallbacks: u64,
    /// On the Pareto front of (tested, seconds) over all points.
    pub pareto: bool,
}

/// Planar (VE + EV) fast-mode runs of the scene already made, by the built
/// structure's `name:params` ([`crate::compare::key`]).
pub type Cache<'a> = std::collections::HashMap<&'a str, &'a RunResult>;

/// Runs `cfg` (the planar classes) on `scene` with `spec`, or takes the run of
/// the same structure and parameters from `cache` (fast mode only: the cached
/// runs are fast-mode runs). Returns the run and the structure's memory.
fn measure<'a>(
    scene: &Scene,
    spec: &str,
    cfg: &Config,
    cache: &Cache<'a>,
) -> Result<(Cow<'a, RunResult>, usize), String> {
    let (a, _) = penumbra_cli::build_accel(spec, scene).map_err(|e| e.to_string())?;
    if cfg.mode == penumbra::geom::Mode::Fast
        && let Some(&r) = cache.get(crate::compare::key(a.as_ref()).as_str())
    {
        return Ok((Cow::Borrowed(r), a.memory_bytes()));
    }
    let r = penumbra::propagate::run(scene, a.as_ref(), cfg, None).map_err(|e| e.to_string())?;
    Ok((Cow::Owned(r), a.memory_bytes()))
}

/// The accuracy-cost sweeps on one scene.
pub fn run_sweeps(
    scene: &Scene,
    cfg: &Config,
    quick: bool,
    full: bool,
    cache: &Cache,
    tick: &dyn Fn(&str),
) -> Result<Vec<Point>, String> {
    let mut families: Vec<(&str, Vec<String>)> = vec![
        ("voxel resolution", [10, 20, 30, 40, 50, 60, 80].iter().map(|r| format!("voxel:res={r}")).collect()),
        ("octree max faces", [1, 2, 4, 8, 16, 32].iter().map(|m| format!("octree:max_faces={m}")).collect()),
        (
            "octree min size",
            ["1", "0.125", "0.03125", "0.0078125", "0.001953125"]
                .iter()
                .map(|m| format!("octree:max_faces=1,min_size={m}"))
                .collect(),
        ),
        ("octree test", ["conservative", "tight"].iter().map(|t| format!("octree:test={t}")).collect()),
        ("k-DOP k (exact)", [6, 14, 18, 26].iter().map(|k| format!("kdop:k={k}")).collect()),
        ("k-DOP k (wrap)", [6, 14, 18, 26].iter().map(|k| format!("kdop:k={k},test=wrap")).collect()),
        (
            "refinement",
            ["kdop:k=6,refine=1", "obb:refine=1", "octree:refine=1", "voxel:res=30,refine=1"]
                .iter()
                .map(|s| s.to_string())
                .collect(),
        ),
    ];
    if quick {
        for f in &mut families {
            f.1.truncate(2);
        }
    }
    let mut pts = Vec::new();
    for (family, specs) in families {
        for spec in specs {
            tick(&spec);
            let (r, _) = measure(scene, &spec, cfg, cache)?;
            pts.push(point(family, &spec, cfg, &r));
        }
    }
    // Fast against exact predicates, on the fastest configuration (and, with
    // `--full`, on brute force: 65 million tested faces, 80 s exact).
    for spec in ["kdop:k=6,refine=1", "brute"] {
        if !full && spec == "brute" {
            continue;
        }
        for mode in [penumbra::geom::Mode::Fast, penumbra::geom::Mode::Exact] {
            tick(&format!("{spec} {}", mode.name()));
            let c = Config { mode, ..cfg.clone() };
            let (r, _) = measure(scene, spec, &c, cache)?;
            pts.push(point(&format!("predicates ({spec})"), spec, &c, &r));
        }
    }
    mark_pareto(&mut pts);
    Ok(pts)
}

fn point(family: &str, spec: &str, cfg: &Config, r: &RunResult) -> Point {
    let tested = r.classes.iter().map(|(_, s)| s.faces_tested).sum();
    let seconds = r.classes.iter().map(|(_, s)| s.seconds).sum();
    Point {
        family: family.into(),
        spec: spec.into(),
        mode: cfg.mode.name().into(),
        tested,
        seconds,
        fallbacks: r.fallbacks,
        pareto: false,
    }
}

fn mark_pareto(pts: &mut [Point]) {
    let front = pareto_front(&pts.iter().map(|p| (p.tested as f64, p.seconds)).collect::<Vec<_>>());
    for (p, f) in pts.iter_mut().zip(front) {
        p.pareto = f;
    }
}

/// Which points `(x, y)` are on the Pareto front of minimising both: no other
/// point is at least as good in both and better in one.
fn pareto_front(pts: &[(f64, f64)]) -> Vec<bool> {
    pts.iter().map(|&(x, y)| !pts.iter().any(|&(qx, qy)| qx <= x && qy <= y && (qx < x || qy < y))).collect()
}

/// One EEE tolerance setting.
#[derive(Clone, Debug, serde::Serialize)]
pub struct TolerancePoint {
    /// The structure.
    pub spec: String,
    /// `--eee-tolerance`.
    pub tolerance: f64,
    /// EEE curves.
    pub curves: u64,
    /// Bisection steps.
    pub refinement_steps: u64,
    /// Valid intervals narrower than the tolerance (no curves).
    pub below_tolerance: u64,
    /// EEE seconds.
    pub seconds: f64,
    /// Against the run at the tightest tolerance: the largest distance (in the
    /// light-edge parameter `t`) from a curve end to the nearest curve end of
    /// the same event there.
    pub max_parameter_error: f64,
    /// The same in space: from a curve endpoint to the nearest endpoint of a
    /// curve of the same event and face, relative to the scene's diagonal.
    pub max_endpoint_error: f64,
    /// Curves of either run without a counterpart of the same event and face
    /// overlapping it in the other (merged, split, lost or extra curves).
    pub unmatched_curves: u64,
}

/// Compares the curves of `run` with those of `reference` (see [`TolerancePoint`]).
///
/// Every curve end of `run` is a parameter where the visible face changes (or a
/// valid interval ends); its error is the distance to the nearest curve end of
/// the same event in `reference` (in `t`), and in space to the nearest endpoint
/// of a reference curve of the same event and face. Curves split or merged by
/// a tolerance leave their extra ends in the other run: those are counted as
/// unmatched curves, not as errors.
fn curve_errors(run: &[Curve], reference: &[Curve], diagonal: f64) -> (f64, f64, u64) {
    use std::collections::BTreeMap;
    // Curves by (event, face), and curve ends by event.
    let by_face = |cs: &[Curve]| {
        let mut m: BTreeMap<(u32, u32), Vec<usize>> = BTreeMap::new();
        for (i, c) in cs.iter().enumerate() {
            m.entry((c.event, c.face)).or_default().push(i);
        }
        m
    };
    let (run_faces, ref_faces) = (by_face(run), by_face(reference));
    let mut ends_of: BTreeMap<u32, Vec<f64>> = BTreeMap::new();
    for c in reference {
        ends_of.entry(c.event).or_default().extend(c.u);
    }
    let range = |c: &Curve| (c.u[0].min(c.u[1]), c.u[0].max(c.u[1]));
    let overlaps = |a: &Curve, b: &Curve| {
        let ((a0, a1), (b0, b1)) = (range(a), range(b));
        a1.min(b1) > a0.max(b0)
    };
    // Curves of `cs` with no overlapping curve of the same event and face in `other`.
    let unmatched_in = |cs: &[Curve], other: &[Curve], other_faces: &BTreeMap<(u32, u32), Vec<usize>>| {
        cs.iter()
            .filter(|c| !other_faces.get(&(c.event, c.face)).is_some_and(|v| v.iter().any(|&i| overlaps(c, &other[i]))))
            .count()
    };
    let (mut du, mut dp) = (0.0f64, 0.0f64);
    for c in run {
        if let Some(ends) = ends_of.get(&c.event) {
            for u in c.u {
                du = du.max(ends.iter().map(|e| (e - u).abs()).fold(f64::INFINITY, f64::min));
            }
        }
        if let Some(same) = ref_faces.get(&(c.event, c.face)) {
            for p in c.points {
                let near = same.iter().flat_map(|&i| reference[i].points).map(|q| (q - p).length());
                dp = dp.max(near.fold(f64::INFINITY, f64::min));
            }
        }
    }
    let unmatched = unmatched_in(run, reference, &ref_faces) + unmatched_in(reference, run, &run_faces);
    (du, dp / diagonal.max(f64::MIN_POSITIVE), unmatched as u64)
}

/// What the EEE refinement tolerance costs (the fastest configuration, EEE only).
pub fn run_tolerance(
    scene: &Scene,
    cfg: &Config,
    quick: bool,
    tick: &dyn Fn(&str),
) -> Result<Vec<TolerancePoint>, String> {
    let spec = "kdop:k=6,refine=1";
    let tols: &[f64] = if quick { &[1e-3, 1e-9] } else { &[1e-2, 1e-4, 1e-6, 1e-9, 1e-12] };
    let mut out = Vec::new();
    let mut runs = Vec::new();
    for &tolerance in tols {
        tick(&format!("EEE tolerance {tolerance:e}"));
        let c = Config {
            classes: penumbra::scene::ClassSpec::List(vec![penumbra::scene::EventClass::Eee]),
            eee_tolerance: tolerance,
            ..cfg.clone()
        };
        let (r, _) = measure(scene, spec, &c, &Cache::new())?;
        let Some((_, st)) = r.classes.first() else { continue };
        out.push(TolerancePoint {
            spec: spec.into(),
            tolerance,
            curves: st.curves,
            refinement_steps: st.refinement_steps,
            below_tolerance: st
                .skipped
                .get(&penumbra::events::SkipReason::IntervalBelowTolerance)
                .copied()
                .unwrap_or(0),
            seconds: st.seconds,
            max_parameter_error: 0.0,
            max_endpoint_error: 0.0,
            unmatched_curves: 0,
        });
        runs.push(r.into_owned().curves);
    }
    // Against the tightest tolerance (the last run).
    let (lo, hi) = scene.bounds();
    let diagonal = (hi - lo).length();
    if let Some(reference) = runs.last() {
        for (p, c) in out.iter_mut().zip(&runs) {
            (p.max_parameter_error, p.max_endpoint_error, p.unmatched_curves) = curve_errors(c, reference, diagonal);
        }
    }
    Ok(out)
}

/// The EEE tolerance table in Markdown (empty without EEE).
pub fn tolerance_table(pts: &[TolerancePoint]) -> String {
    if pts.is_empty() {
        return String::new();
    }
    let mut s = format!(
        "## EEE visibility tolerance\n\n`{}`, EEE only: every parameter where the visible face changes is located by bisection to the tolerance; valid intervals narrower than it give no curves. The error columns compare each run with the tightest tolerance (the last row): the largest distance from a curve end to the nearest curve end of the same event there (in the light-edge parameter `t`), the same for endpoints in space on the same face (relative to the scene diagonal), and the curves of either run with no overlapping curve of the same event and face in the other (curves split, merged, lost or gained).\n\n| tolerance | curves | refinement steps | intervals below tolerance | time [s] | largest breakpoint error [t] | largest endpoint error / diagonal | unmatched curves |\n|---:|---:|---:|---:|---:|---:|---:|---:|\n",
        pts[0].spec
    );
    for p in pts {
        let _ = writeln!(
            s,
            "| {:e} | {} | {} | {} | {:.3} | {:.2e} | {:.2e} | {} |",
            p.tolerance,
            p.curves,
            p.refinement_steps,
            p.below_tolerance,
            p.seconds,
            p.max_parameter_error,
            p.max_endpoint_error,
            p.unmatched_curves
        );
    }
    s
}

/// The sweep tables in Markdown.
pub fn sweep_tables(pts: &[Point]) -> String {
    let mut s = String::from(
        "## What accuracy costs in time\n\nVE + EV on the scene; `*` marks the Pareto front of (tested faces, time) over all rows.\n\n",
    );
    let mut fam = String::new();
    for p in pts {
        if p.family != fam {
            fam = p.family.clone();
            let _ = writeln!(
                s,
                "\n### {fam}\n\n| configuration | predicates | tested faces | time [s] | fallbacks | front |\n|---|---|---:|---:|---:|:-:|"
            );
        }
        let _ = writeln!(
            s,
            "| {} | {} | {} | {:.3} | {} | {} |",
            p.spec,
            p.mode,
            p.tested,
            p.seconds,
            p.fallbacks,
            if p.pareto { "*" } else { "" }
        );
    }
    s
}

/// Scaling: the scene mirrored 1×, 2×, 4×, 8× (16× with `full`).
#[derive(Clone, Debug, serde::Serialize)]
pub struct ScalePoint {
    /// Structure.
    pub spec: String,
    /// Triangles.
    pub triangles: usize,
    /// VE + EV seconds.
    pub seconds: f64,
    /// Memory, bytes.
    pub memory: usize,
}

/// The scene mirrored `copies` times (a power of two): reflections across the
/// faces of its bounding box, alternating axes x and z.
pub fn mirrored(scene: &Scene, copies: usize) -> Result<Scene, String> {
    let mut tris = scene.triangle_positions();
    let (mut lo, mut hi) = scene.bounds();
    let mut n = 1;
    let mut axis = 0;
    while n < copies {
        let edge = hi[axis];
        let refl: Vec<[glam::DVec3; 3]> = tris
            .iter()
            .map(|t| {
                let m = t.map(|mut p| {
                    p[axis] = 2.0 * edge - p[axis];
                    p
                });
                [m[0], m[2], m[1]]
            })
            .collect();
        tris.extend(refl);
        hi[axis] = 2.0 * edge - lo[axis];
        lo[axis] = lo[axis].min(hi[axis]);
        n *= 2;
        axis = if axis == 0 { 2 } else { 0 };
    }
    let name = format!("{} x{copies}", scene.name);
    Scene::build(&name, &scene.source, &tris, scene.light.clone(), None).map_err(|e| e.to_string())
}

/// Runs the scaling study.
pub fn run_scaling(
    scene: &Scene,
    cfg: &Config,
    full: bool,
    quick: bool,
    cache: &Cache,
    tick: &dyn Fn(&str),
) -> Result<Vec<ScalePoint>, String> {
    let counts: &[usize] = if quick {
        &[1, 2]
    } else if full {
        &[1, 2, 4, 8, 16]
    } else {
        &[1, 2, 4, 8]
    };
    // One configuration per structure crate; with `--full` also the wrapped
    // 26-DOP and the refined 6-DOP (the slowest and the fastest of table 2).
    let mut specs = vec!["voxel:res=30", "octree", "kdop:k=6", "obb"];
    if full {
        specs.extend(["kdop:k=26,test=wrap", "kdop:k=6,refine=1"]);
    }
    let mut out = Vec::new();
    let none = Cache::new();
    for &c in counts {
        // (One copy is the scene itself: its runs are in the cache.)
        let copies;
        let s = if c == 1 {
            scene
        } else {
            copies = mirrored(scene, c)?;
            &copies
        };
        for &spec in &specs {
            tick(&format!("{spec} x{c}"));
            let (r, memory) = measure(s, spec, cfg, if c == 1 { cache } else { &none })?;
            out.push(ScalePoint {
                spec: spec.into(),
                triangles: s.triangles.len(),
                seconds: r.classes.iter().map(|(_, x)| x.seconds).sum(),
                memory,
            });
        }
    }
    Ok(out)
}

/// Least-squares slope of log(y) against log(x).
pub fn loglog_slope(xy: &[(f64, f64)]) -> f64 {
    let pts: Vec<(f64, f64)> = xy.iter().filter(|(x, y)| *x > 0.0 && *y > 0.0).map(|(x, y)| (x.ln(), y.ln())).collect();
    let n = pts.len() as f64;
    if n < 2.0 {
        return f64::NAN;
    }
    let (mx, my) = (pts.iter().map(|p| p.0).sum::<f64>() / n, pts.iter().map(|p| p.1).sum::<f64>() / n);
    let (sxy, sxx) = pts.iter().fold((0.0, 0.0), |(a, b), p| (a + (p.0 - mx) * (p.1 - my), b + (p.0 - mx).powi(2)));
    sxy / sxx
}

/// The scaling table in Markdown.
pub fn scaling_table(pts: &[ScalePoint]) -> String {
    let mut s = String::from(
        "## Scaling: the scene mirrored\n\n| structure | triangles | time [s] | memory [kB] |\n|---|---:|---:|---:|\n",
    );
    for p in pts {
        let _ = writeln!(s, "| {} | {} | {:.3} | {:.1} |", p.spec, p.triangles, p.seconds, p.memory as f64 / 1024.0);
    }
    let _ = writeln!(s, "\nFitted log-log slopes against triangles:\n\n| structure | time | memory |\n|---|---:|---:|");
    let mut specs: Vec<&str> = pts.iter().map(|p| p.spec.as_str()).collect();
    specs.dedup();
    let mut seen = Vec::new();
    for spec in specs {
        if seen.contains(&spec) {
            continue;
        }
        seen.push(spec);
        let t: Vec<(f64, f64)> =
            pts.iter().filter(|p| p.spec == spec).map(|p| (p.triangles as f64, p.seconds)).collect();
        let m: Vec<(f64, f64)> =
            pts.iter().filter(|p| p.spec == spec).map(|p| (p.triangles as f64, p.memory as f64)).collect();
        let _ = writeln!(s, "| {spec} | {:.2} | {:.2} |", loglog_slope(&t), loglog_slope(&m));
    }
    s
}

static FONT: &[u8] = include_bytes!("../assets/DejaVuSans.ttf");

/// Registers the bundled font (PNG text needs it).
pub fn register_font() {
    let _ = plotters::style::register_font("sans-serif", FontStyle::Normal, FONT);
}

pub(crate) fn palette(i: usize) -> RGBColor {
    const C: [RGBColor; 10] = [
        RGBColor(31, 119, 180),
        RGBColor(255, 127, 14),
        RGBColor(44, 160, 44),
        RGBColor(214, 39, 40),
        RGBColor(148, 103, 189),
        RGBColor(140, 86, 75),
        RGBColor(227, 119, 194),
        RGBColor(127, 127, 127),
        RGBColor(188, 189, 34),
        RGBColor(23, 190, 207),
    ];
    C[i % C.len()]
}

/// Tick positions 1, 2, 5 × 10^k inside [lo, hi] (at least two).
pub(crate) fn keys(lo: f64, hi: f64) -> Vec<f64> {
    // 1-2-5 per decade; on a range too narrow for three of them, every
    // integer mantissa (and halves); failing that, three points inside.
    let per_decade = |ms: &[f64]| {
        let mut v = Vec::new();
        let mut e = lo.log10().floor() as i32 - 1;
        while 10f64.powi(e) <= hi * 10.0 {
            for &m in ms {
                let x = m * 10f64.powi(e);
                if lo <= x && x <= hi {
                    v.push(x);
                }
            }
            e += 1;
        }
        v
    };
    let mut v = per_decade(&[1.0, 2.0, 5.0]);
    if v.len() < 3 {
        v = per_decade(&[1.0, 1.5, 2.0, 2.5, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0]);
    }
    if v.len() < 2 {
        let r = hi / lo;
        v = vec![lo * r.powf(0.2), lo * r.sqrt(), lo * r.powf(0.8)];
    }
    v
}

/// A number with three significant digits.
pub(crate) fn sig(v: f64) -> String {
    if v == 0.0 || !v.is_finite() {
        return format!("{v}");
    }
    let d = (2 - v.abs().log10().floor() as i32).max(0) as usize;
    let t = format!("{v:.d$}");
    if t.contains('.') { t.trim_end_matches('0').trim_end_matches('.').to_string() } else { t }
}

/// 1.2M, 350k, 42 …
pub(crate) fn si(v: f64) -> String {
    if v >= 1e6 {
        format!("{:.1}M", v / 1e6)
    } else if v >= 1e3 {
        format!("{:.0}k", v / 1e3)
    } else {
        format!("{v:.0}")
    }
}

fn draw_tradeoff<DB: DrawingBackend>(
    root: DrawingArea<DB, plotters::coord::Shift>,
    pts: &[Point],
    title: &str,
) -> Result<(), String>
where
    DB::ErrorType: 'static,
{
    let e = |x: DrawingAreaErrorKind<DB::ErrorType>| x.to_string();
    root.fill(&WHITE).map_err(e)?;
    // Brute force's predicate comparison stays in the table: on the plot it
    // would squeeze every structure into one corner.
    let pts: Vec<&Point> = pts.iter().filter(|p| p.spec != "brute").collect();
    let (t0, t1) = pts.iter().fold((f64::INFINITY, 0.0f64), |(a, b), p| (a.min(p.seconds), b.max(p.seconds)));
    let (f0, f1) =
        pts.iter().fold((f64::INFINITY, 0.0f64), |(a, b), p| (a.min(p.tested as f64), b.max(p.tested as f64)));
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 22))
        .margin(14)
        .x_label_area_size(48)
        .y_label_area_size(80)
        .build_cartesian_2d(
            (t0 * 0.8..t1 * 1.25).log_scale().with_key_points(keys(t0 * 0.8, t1 * 1.25)),
            (f0 * 0.7..f1 * 1.5).log_scale().with_key_points(keys(f0 * 0.7, f1 * 1.5)),
        )
        .map_err(e)?;
    chart
        .configure_mesh()
        .x_desc("VE + EV time [s] (log)")
        .y_desc("faces tested (log)")
        .x_label_formatter(&|x| sig(*x))
        .y_label_formatter(&|y| si(*y))
        .label_style(("sans-serif", 14))
        .axis_desc_style(("sans-serif", 16))
        .draw()
        .map_err(e)?;
    let mut families: Vec<&str> = Vec::new();
    for p in &pts {
        if !families.contains(&p.family.as_str()) {
            families.push(&p.family);
        }
    }
    for (i, fam) in families.iter().enumerate() {
        let c = palette(i);
        let series: Vec<(f64, f64)> =
            pts.iter().filter(|p| &p.family == fam).map(|p| (p.seconds, p.tested as f64)).collect();
        chart.draw_series(LineSeries::new(series.clone(), c.stroke_width(1))).map_err(e)?;
        chart
            .draw_series(series.iter().map(|&(x, y)| Circle::new((x, y), 4, c.filled())))
            .map_err(e)?
            .label(*fam)
            .legend(move |(x, y)| Circle::new((x + 8, y), 4, c.filled()));
    }
    // The Pareto front: black rings.
    chart
        .draw_series(
            pts.iter()
                .filter(|p| p.pareto)
                .map(|p| Circle::new((p.seconds, p.tested as f64), 8, BLACK.stroke_width(2))),
        )
        .map_err(e)?
        .label("Pareto front")
        .legend(|(x, y)| Circle::new((x + 8, y), 6, BLACK.stroke_width(2)));
    legend_and_present(&mut chart, &root, SeriesLabelPosition::UpperRight)
}

fn draw_scaling<DB: DrawingBackend>(
    root: DrawingArea<DB, plotters::coord::Shift>,
    pts: &[ScalePoint],
) -> Result<(), String>
where
    DB::ErrorType: 'static,
{
    let e = |x: DrawingAreaErrorKind<DB::ErrorType>| x.to_string();
    root.fill(&WHITE).map_err(e)?;
    let (n0, n1) =
        pts.iter().fold((f64::INFINITY, 0.0f64), |(a, b), p| (a.min(p.triangles as f64), b.max(p.triangles as f64)));
    let (t0, t1) = pts.iter().fold((f64::INFINITY, 0.0f64), |(a, b), p| (a.min(p.seconds), b.max(p.seconds)));
    let mut chart = ChartBuilder::on(&root)
        .caption("Scaling: VE + EV time against scene size", ("sans-serif", 22))
        .margin(14)
        .x_label_area_size(48)
        .y_label_area_size(70)
        .build_cartesian_2d(
            (n0 * 0.8..n1 * 1.25).log_scale().with_key_points(keys(n0 * 0.8, n1 * 1.25)),
            (t0 * 0.7..t1 * 1.5).log_scale().with_key_points(keys(t0 * 0.7, t1 * 1.5)),
        )
        .map_err(e)?;
    chart
        .configure_mesh()
        .x_desc("triangles (log)")
        .y_desc("time [s] (log)")
        .x_label_formatter(&|x| si(*x))
        .y_label_formatter(&|y| sig(*y))
        .label_style(("sans-serif", 14))
        .axis_desc_style(("sans-serif", 16))
        .draw()
        .map_err(e)?;
    let mut specs: Vec<&str> = Vec::new();
    for p in pts {
        if !specs.contains(&p.spec.as_str()) {
            specs.push(&p.spec);
        }
    }
    for (i, spec) in specs.iter().enumerate() {
        let c = palette(i);
        let series: Vec<(f64, f64)> =
            pts.iter().filter(|p| &p.spec == spec).map(|p| (p.triangles as f64, p.seconds)).collect();
        let slope = loglog_slope(&series);
        chart
            .draw_series(LineSeries::new(series.clone(), c.stroke_width(2)).point_size(4))
            .map_err(e)?
            .label(format!("{spec} (slope {slope:.2})"))
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 16, y)], c.stroke_width(2)));
    }
    legend_and_present(&mut chart, &root, SeriesLabelPosition::UpperLeft)
}

fn draw_tolerance<DB: DrawingBackend>(
    root: DrawingArea<DB, plotters::coord::Shift>,
    pts: &[TolerancePoint],
) -> Result<(), String>
where
    DB::ErrorType: 'static,
{
    let e = |x: DrawingAreaErrorKind<DB::ErrorType>| x.to_string();
    root.fill(&WHITE).map_err(e)?;
    // The reference run (error 0) has no place on a log axis.
    let pts: Vec<&TolerancePoint> = pts.iter().filter(|p| p.max_parameter_error > 0.0).collect();
    if pts.is_empty() {
        return Ok(());
    }
    let (t0, t1) = pts.iter().fold((f64::INFINITY, 0.0f64), |(a, b), p| (a.min(p.seconds), b.max(p.seconds)));
    let (e0, e1) = pts
        .iter()
        .fold((f64::INFINITY, 0.0f64), |(a, b), p| (a.min(p.max_parameter_error), b.max(p.max_parameter_error)));
    let mut chart = ChartBuilder::on(&root)
        .caption("EEE: what the visibility tolerance costs", ("sans-serif", 22))
        .margin(14)
        .x_label_area_size(48)
        .y_label_area_size(80)
        .build_cartesian_2d(
            (t0 * 0.7..t1 * 1.5).log_scale().with_key_points(keys(t0 * 0.7, t1 * 1.5)),
            (e0 * 0.3..e1 * 3.0).log_scale().with_key_points(keys(e0 * 0.3, e1 * 3.0)),
        )
        .map_err(e)?;
    chart
        .configure_mesh()
        .x_desc("EEE time [s] (log)")
        .y_desc("largest breakpoint error [t] vs tightest tolerance (log)")
        .x_label_formatter(&|x| sig(*x))
        .y_label_formatter(&|y| format!("{y:.0e}"))
        .label_style(("sans-serif", 14))
        .axis_desc_style(("sans-serif", 16))
        .draw()
        .map_err(e)?;
    // Points, not a line: neither time nor error need be monotone in the tolerance.
    let c = palette(0);
    chart
        .draw_series(pts.iter().map(|p| Circle::new((p.seconds, p.max_parameter_error), 5, c.filled())))
        .map_err(e)?
        .label("tolerance setting")
        .legend(move |(x, y)| Circle::new((x + 8, y), 4, c.filled()));
    // The Pareto front of (time, error): no other setting is both faster and
    // more accurate.
    let front = pareto_front(&pts.iter().map(|p| (p.seconds, p.max_parameter_error)).collect::<Vec<_>>());
    chart
        .draw_series(
            pts.iter()
                .zip(&front)
                .filter(|(_, f)| **f)
                .map(|(p, _)| Circle::new((p.seconds, p.max_parameter_error), 8, BLACK.stroke_width(2))),
        )
        .map_err(e)?
        .label("Pareto front (time, error)")
        .legend(|(x, y)| Circle::new((x + 8, y), 6, BLACK.stroke_width(2)));
    // Labels beside their points, moved down past any label already placed
    // (settings of nearly equal time and error would print over each other).
    let style = TextStyle::from(("sans-serif", 14).into_font());
    let mut placed: Vec<(i32, i32, i32, i32)> = Vec::new();
    let mut order: Vec<&&TolerancePoint> = pts.iter().collect();
    order.sort_by(|a, b| b.max_parameter_error.total_cmp(&a.max_parameter_error));
    for p in order {
        let text = format!("tolerance {:.0e}", p.tolerance);
        let (w, h) = root.estimate_text_size(&text, &style).map_err(e)?;
        let (w, h) = (w as i32, h as i32 + 2);
        let (px, py) = chart.backend_coord(&(p.seconds, p.max_parameter_error));
        let (x, mut y) = (px + 10, py - h / 2);
        while placed.iter().any(|&(x0, y0, x1, y1)| x < x1 && x0 < x + w && y < y1 && y0 < y + h) {
            y += h;
        }
        placed.push((x, y, x + w, y + h));
        root.draw(&Text::new(text, (x, y), style.clone())).map_err(e)?;
    }
    legend_and_present(&mut chart, &root, SeriesLabelPosition::UpperRight)
}

/// The series legend at `position`, then the finished plot.
pub(crate) fn legend_and_present<'a, DB: DrawingBackend + 'a, CT: plotters::coord::CoordTranslate>(
    chart: &mut ChartContext<'a, DB, CT>,
    root: &DrawingArea<DB, plotters::coord::Shift>,
    position: SeriesLabelPosition,
) -> Result<(), String>
where
    DB::ErrorType: 'static,
{
    let e = |x: DrawingAreaErrorKind<DB::ErrorType>| x.to_string();
    chart
        .configure_series_labels()
        .position(position)
        .label_font(("sans-serif", 13))
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .draw()
        .map_err(e)?;
    root.present().map_err(e)
}

/// Writes `NAME.svg` and `NAME.png` for every plot.
pub fn plots(
    out: &Path,
    pts: &[Point],
    scale: &[ScalePoint],
    tolerance: &[TolerancePoint],
    scene: &str,
) -> Result<Vec<String>, String> {
    register_font();
    let title = format!("What accuracy costs: faces tested against time ({scene})");
    let mut files = Vec::new();
    let tr = out.join("tradeoff.svg");
    draw_tradeoff(SVGBackend::new(&tr, (1100, 720)).into_drawing_area(), pts, &title)?;
    let tp = out.join("tradeoff.png");
    draw_tradeoff(BitMapBackend::new(&tp, (1100, 720)).into_drawing_area(), pts, &title)?;
    files.extend([tr, tp]);
    if !scale.is_empty() {
        let ss = out.join("scaling.svg");
        draw_scaling(SVGBackend::new(&ss, (1000, 680)).into_drawing_area(), scale)?;
        let sp = out.join("scaling.png");
        draw_scaling(BitMapBackend::new(&sp, (1000, 680)).into_drawing_area(), scale)?;
        files.extend([ss, sp]);
    }
    if tolerance.iter().any(|p| p.max_parameter_error > 0.0) {
        let ts = out.join("eee_tolerance.svg");
        draw_tolerance(SVGBackend::new(&ts, (1000, 680)).into_drawing_area(), tolerance)?;
        let tp = out.join("eee_tolerance.png");
        draw_tolerance(BitMapBackend::new(&tp, (1000, 680)).into_drawing_area(), tolerance)?;
        files.extend([ts, tp]);
    }
    Ok(files.iter().map(|p| p.display().to_string()).collect())
}
