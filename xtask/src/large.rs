//! `cargo xtask compare --large`: penumbra at the size of users' models.
//!
//! * The generated building (≈ 250k triangles, [`crate::scenes::building`])
//!   and dense boxes (≈ 40k, [`crate::scenes::dense_boxes`]), written by
//!   `cargo xtask scenes` when missing: every class the scene calls for
//!   through the default structure, each class alone so that its time splits
//!   into enumeration and propagation and its peak resident memory is its
//!   own; each class at one thread and at the configured count (default two)
//!   for the parallel efficiency.
//! * The interior mirrored 1× … 32× (5k … 166k triangles), every class
//!   through the default structure: the fitted log-log slopes of time and
//!   peak memory against triangles, and of memory against the output
//!   (events + curves), per class and phase, so that a phase that grows
//!   faster than linear is named.
//!
//! The targets the numbers are held to are in the report beside them
//! ([`TARGETS`]); the report goes to `target/compare/large.md` and
//! `large.json`. A run that would pass the memory limit stops with an error
//! naming the scene, class and phase ([`penumbra_cli::memory`]).

use crate::compare::Options;
use penumbra::propagate::{Config, Progress, Reach};
use penumbra::scene::{ClassSpec, EventClass, Scene};
use penumbra_cli::memory::{MemoryGuard, gib};
use std::fmt::Write as _;
use std::path::Path;
use std::sync::Mutex;
use std::time::Instant;

/// One class of one scene, run alone.
#[derive(Clone, Debug, serde::Serialize)]
pub struct ClassRun {
    /// The class.
    pub class: String,
    /// Events, curves, faces tested and intersected.
    pub events: u64,
    pub curves: u64,
    pub faces_tested: u64,
    pub faces_intersected: u64,
    /// Seconds from the start to the first propagated event (enumeration,
    /// with the class's caches), and from there to the end.
    pub enumerate_seconds: f64,
    pub propagate_seconds: f64,
    /// Peak resident memory of the process during the class, bytes (`None`
    /// where the system does not say).
    pub peak_memory: Option<u64>,
    /// The same during the enumeration (to the first propagated event) and
    /// during the propagation.
    pub enumerate_peak_memory: Option<u64>,
    pub propagate_peak_memory: Option<u64>,
}

impl ClassRun {
    fn seconds(&self) -> f64 {
        self.enumerate_seconds + self.propagate_seconds
    }
}

/// A scene's classes at the configured threads and at one.
#[derive(Clone, Debug, serde::Serialize)]
pub struct SceneRun {
    pub scene: String,
    pub triangles: usize,
    pub threads: usize,
    pub build_seconds: f64,
    /// `whole` or `visible` (`--reach`).
    pub reach: String,
    pub classes: Vec<ClassRun>,
    /// The same at one thread (empty when not measured).
    pub one_thread: Vec<ClassRun>,
}

/// The targets the report checks, as (what, limit) with the unit implied.
pub const TARGETS: &str = "building: VE + EV < 20 s, all classes < 60 s, peak memory < 4 GB; dense boxes: all classes \
                           with peak memory < 1 GB; mirrored interior: time slope ≤ 1.15, memory slope ≤ 1.05; \
                           threads: efficiency ≥ 90 %";

/// Runs `class` alone on `scene` through `accel`: counts, phase times, peak
/// memory; `guard` told the phase.
fn run_class(
    scene: &Scene,
    accel: &dyn penumbra::accel::Accelerator,
    cfg: &Config,
    class: EventClass,
    guard: &MemoryGuard,
) -> Result<ClassRun, String> {
    let c = Config { classes: ClassSpec::List(vec![class]), ..cfg.clone() };
    // (When the propagation started, and the enumeration's peak memory.)
    let started: Mutex<Option<(Instant, Option<u64>)>> = Mutex::new(None);
    let name = &scene.name;
    let progress = |p: Progress| match p {
        Progress::Enumerate(c) => guard.set_phase(format!("{} enumeration on {name}", c.name())),
        Progress::Start(c, n) => {
            guard.set_phase(format!("{} propagation of {n} events on {name}", c.name()));
            let peak = penumbra_cli::peak_memory();
            penumbra_cli::reset_peak_memory();
            if let Ok(mut s) = started.lock() {
                *s = Some((Instant::now(), peak));
            }
        }
        _ => {}
    };
    penumbra_cli::reset_peak_memory();
    let t0 = Instant::now();
    let r = penumbra::propagate::run(scene, accel, &c, Some(&progress)).map_err(|e| e.to_string())?;
    let end = Instant::now();
    let propagate_peak_memory = penumbra_cli::peak_memory();
    let (mid, enumerate_peak_memory) = started.lock().ok().and_then(|s| *s).unwrap_or((end, propagate_peak_memory));
    let peak_memory = enumerate_peak_memory.max(propagate_peak_memory);
    let st = r.class(class).ok_or_else(|| format!("{class:?} did not run"))?;
    Ok(ClassRun {
        class: class.name().into(),
        events: st.events,
        curves: st.curves,
        faces_tested: st.faces_tested,
        faces_intersected: st.faces_intersected,
        enumerate_seconds: (mid - t0).as_secs_f64(),
        propagate_seconds: (end - mid).as_secs_f64(),
        peak_memory,
        enumerate_peak_memory,
        propagate_peak_memory,
    })
}

/// Every class `scene` calls for, through the default structure, at the
/// configured threads and (with `one_thread`) at one.
fn run_scene(scene: &Scene, cfg: &Config, one_thread: bool, guard: &MemoryGuard) -> Result<SceneRun, String> {
    let classes = penumbra::propagate::resolve_classes(scene, &cfg.classes).map_err(|e| e.to_string())?;
    guard.set_phase(format!("the build of {} on {}", penumbra::structures::DEFAULT, scene.name));
    let (accel, build_seconds) =
        penumbra_cli::build_accel(penumbra::structures::DEFAULT, scene).map_err(|e| e.to_string())?;
    let threads = cfg.threads.unwrap_or_else(rayon::current_num_threads);
    let runs = |cfg: &Config| -> Result<Vec<ClassRun>, String> {
        classes.iter().map(|&c| run_class(scene, accel.as_ref(), cfg, c, guard)).collect()
    };
    let at_n = runs(&Config { threads: Some(threads), ..cfg.clone() })?;
    let at_1 = if one_thread && threads > 1 { runs(&Config { threads: Some(1), ..cfg.clone() })? } else { Vec::new() };
    Ok(SceneRun {
        scene: scene.name.clone(),
        triangles: scene.triangles.len(),
        threads,
        build_seconds,
        reach: cfg.reach.name().into(),
        classes: at_n,
        one_thread: at_1,
    })
}

/// The large-scene report (see the module): the Markdown, also written with
/// the JSON under `out`.
pub fn run(root: &Path, opts: &Options, out: &Path) -> Result<String, String> {
    let guard = MemoryGuard::start(penumbra_cli::memory::default_limit().unwrap_or(u64::MAX), "the large scenes");
    // The large scenes are not committed: written here when missing or stale.
    let stale = crate::scenes::run(root, false).map_err(|e| format!("cargo xtask scenes: {e}"))?;
    for s in &stale {
        eprintln!("wrote {s}");
    }
    let classes: ClassSpec = match &opts.classes {
        Some(c) => c.parse().map_err(|e| format!("--classes: {e}"))?,
        None => ClassSpec::Auto,
    };
    let reach: Reach = opts.reach.unwrap_or(penumbra_cli::ReachArg::Visible).into();
    let cfg = Config { classes, threads: opts.threads, reach, ..Config::default() };
    let mut scenes = Vec::new();
    for name in ["building", "dense_boxes"] {
        guard.set_phase(format!("loading {name}"));
        let scene = penumbra::scene::load(&root.join(format!("scenes/{name}.toml"))).map_err(|e| e.to_string())?;
        eprintln!("{name}: {} triangles", scene.triangles.len());
        scenes.push(run_scene(&scene, &cfg, true, &guard)?);
    }
    // The mirrored interior.
    let interior = penumbra::scene::load(&root.join("scenes/interior.toml")).map_err(|e| e.to_string())?;
    let mut scaling = Vec::new();
    for copies in [1, 2, 4, 8, 16, 32] {
        guard.set_phase(format!("mirroring the interior {copies}×"));
        let s = if copies == 1 { interior.clone() } else { crate::sweeps::mirrored(&interior, copies)? };
        eprintln!("interior x{copies}: {} triangles", s.triangles.len());
        scaling.push(run_scene(&s, &cfg, false, &guard)?);
    }
    let md = markdown(&scenes, &scaling);
    std::fs::create_dir_all(out).map_err(|e| format!("{}: {e}", out.display()))?;
    let json = serde_json::json!({ "scenes": scenes, "scaling": scaling, "targets": TARGETS });
    let write = |name: &str, text: &str| {
        let p = out.join(name);
        std::fs::write(&p, text).map_err(|e| format!("{}: {e}", p.display()))
    };
    write("large.json", &serde_json::to_string_pretty(&json).expect("the report serialises"))?;
    write("large.md", &md)?;
    Ok(md)
}

fn total(runs: &[ClassRun], which: &[&str]) -> f64 {
    runs.iter().filter(|r| which.is_empty() || which.contains(&r.class.as_str())).map(ClassRun::seconds).sum()
}

fn peak(runs: &[ClassRun]) -> Option<u64> {
    runs.iter().filter_map(|r| r.peak_memory).max()
}

fn mem(m: Option<u64>) -> String {
    m.map(gib).unwrap_or_else(|| "-".into())
}

/// The Markdown report.
pub fn markdown(scenes: &[SceneRun], scaling: &[SceneRun]) -> String {
    let mut s = String::from("# penumbra compare --large\n\n");
    let _ = writeln!(s, "Targets: {TARGETS}.\n");
    for sc in scenes {
        let _ = writeln!(
            s,
            "## {} — {} triangles, `{}` (build {:.2} s), {} threads, reach `{}`\n",
            sc.scene,
            sc.triangles,
            penumbra::structures::DEFAULT,
            sc.build_seconds,
            sc.threads,
            sc.reach
        );
        if sc.reach == Reach::Visible.name() {
            let _ = writeln!(
                s,
                "(VE and EV wedges explored in shells from their feature until settled: intersected counts the faces \
                 met within the shells explored, not every face a wedge meets.)\n"
            );
        }
        let _ = writeln!(
            s,
            "| class | events | curves | tested / intersected | enumeration [s] | propagation [s] | total [s] | peak memory: enumeration | propagation | 1 thread [s] | efficiency |\n|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"
        );
        for r in &sc.classes {
            let one = sc.one_thread.iter().find(|o| o.class == r.class);
            let _ = writeln!(
                s,
                "| {} | {} | {} | {} | {:.2} | {:.2} | {:.2} | {} | {} | {} | {} |",
                r.class,
                r.events,
                r.curves,
                if r.faces_intersected == 0 {
                    "-".into()
                } else {
                    format!("{:.2}", r.faces_tested as f64 / r.faces_intersected as f64)
                },
                r.enumerate_seconds,
                r.propagate_seconds,
                r.seconds(),
                mem(r.enumerate_peak_memory),
                mem(r.propagate_peak_memory),
                one.map(|o| format!("{:.2}", o.seconds())).unwrap_or_else(|| "-".into()),
                one.map(|o| format!("{:.0} %", 100.0 * o.seconds() / (sc.threads as f64 * r.seconds())))
                    .unwrap_or_else(|| "-".into()),
            );
        }
        let _ = writeln!(
            s,
            "\nVE + EV {:.1} s; all classes {:.1} s; peak memory {}.\n",
            total(&sc.classes, &["VE", "EV"]),
            total(&sc.classes, &[]),
            mem(peak(&sc.classes))
        );
    }
    if !scaling.is_empty() {
        let _ = writeln!(
            s,
            "## The interior mirrored, `{}`, reach `{}`\n\n| copies | triangles | VE + EV [s] | all classes [s] | events + curves | peak memory |\n|---:|---:|---:|---:|---:|---:|",
            penumbra::structures::DEFAULT,
            scaling[0].reach
        );
        for (i, sc) in scaling.iter().enumerate() {
            let output: u64 = sc.classes.iter().map(|r| r.events + r.curves).sum();
            let _ = writeln!(
                s,
                "| {} | {} | {:.2} | {:.2} | {output} | {} |",
                1usize << i,
                sc.triangles,
                total(&sc.classes, &["VE", "EV"]),
                total(&sc.classes, &[]),
                mem(peak(&sc.classes))
            );
        }
        let slope = |f: &dyn Fn(&SceneRun) -> f64| {
            let pts: Vec<(f64, f64)> = scaling.iter().map(|sc| (sc.triangles as f64, f(sc))).collect();
            crate::sweeps::loglog_slope(&pts)
        };
        let out_slope = |f: &dyn Fn(&SceneRun) -> f64| {
            let pts: Vec<(f64, f64)> = scaling
                .iter()
                .map(|sc| (sc.classes.iter().map(|r| (r.events + r.curves) as f64).sum(), f(sc)))
                .collect();
            crate::sweeps::loglog_slope(&pts)
        };
        let peak_of = |sc: &SceneRun| peak(&sc.classes).unwrap_or(0) as f64;
        let _ = writeln!(
            s,
            "\nFitted log-log slopes against triangles: VE + EV time {:.2}, all classes' time {:.2}, peak memory {:.2} \
             (against events + curves: {:.2}).\n",
            slope(&|sc| total(&sc.classes, &["VE", "EV"])),
            slope(&|sc| total(&sc.classes, &[])),
            slope(&peak_of),
            out_slope(&peak_of),
        );
        let _ = writeln!(
            s,
            "Per class and phase (slope against triangles; above 1.15 grows faster than linear):\n\n| class | events | enumeration | propagation | tested faces | peak memory |\n|---|---:|---:|---:|---:|---:|"
        );
        let names: Vec<String> = scaling[0].classes.iter().map(|r| r.class.clone()).collect();
        for name in &names {
            let of = |f: &dyn Fn(&ClassRun) -> f64| {
                slope(&|sc| sc.classes.iter().find(|r| &r.class == name).map(f).unwrap_or(f64::NAN))
            };
            let _ = writeln!(
                s,
                "| {name} | {:.2} | {:.2} | {:.2} | {:.2} | {:.2} |",
                of(&|r| r.events as f64),
                of(&|r| r.enumerate_seconds),
                of(&|r| r.propagate_seconds),
                of(&|r| r.faces_tested as f64),
                of(&|r| r.peak_memory.unwrap_or(0) as f64),
            );
        }
        s.push('\n');
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    fn class(name: &str, n: u64, seconds: f64, peak: u64) -> ClassRun {
        ClassRun {
            class: name.into(),
            events: n,
            curves: n / 2,
            faces_tested: 3 * n,
            faces_intersected: n,
            enumerate_seconds: seconds / 4.0,
            propagate_seconds: 3.0 * seconds / 4.0,
            peak_memory: Some(peak),
            enumerate_peak_memory: Some(peak / 2),
            propagate_peak_memory: Some(peak),
        }
    }

    /// The report states the targets, each scene's classes with their
    /// efficiency, and slopes fitted to the mirrored runs (here built to be
    /// exactly 1 for time and 2 for memory).
    #[test]
    fn the_report_gives_targets_efficiencies_and_fitted_slopes() {
        let scene = SceneRun {
            scene: "building".into(),
            triangles: 1000,
            threads: 2,
            build_seconds: 0.1,
            reach: "visible".into(),
            classes: vec![class("VE", 10, 2.0, 1 << 30), class("EV", 10, 1.0, 1 << 29)],
            one_thread: vec![class("VE", 10, 3.6, 1 << 30)],
        };
        let scaling: Vec<SceneRun> = (0..4)
            .map(|i| {
                let k = 1u64 << i;
                SceneRun {
                    scene: format!("interior x{k}"),
                    triangles: 1000 * k as usize,
                    threads: 2,
                    build_seconds: 0.0,
                    reach: "whole".into(),
                    classes: vec![class("VE", 10 * k, 0.5 * k as f64, (1u64 << 20) * k * k)],
                    one_thread: Vec::new(),
                }
            })
            .collect();
        let md = markdown(&[scene], &scaling);
        assert!(md.contains(TARGETS), "{md}");
        assert!(md.contains("2 threads, reach `visible`") && md.contains("within the shells explored"), "{md}");
        assert!(md.contains("mirrored, `kdop:k=6,refine=wedge`, reach `whole`"), "{md}");
        assert!(
            md.contains("| VE | 10 | 5 | 3.00 | 0.50 | 1.50 | 2.00 | 512.0 MiB | 1.00 GiB | 3.60 | 90 % |"),
            "{md}"
        );
        assert!(md.contains("| EV | 10 | 5 | 3.00 | 0.25 | 0.75 | 1.00 | 256.0 MiB | 512.0 MiB | - | - |"), "{md}");
        assert!(md.contains("VE + EV 3.0 s; all classes 3.0 s; peak memory 1.00 GiB."), "{md}");
        assert!(md.contains("VE + EV time 1.00, all classes' time 1.00, peak memory 2.00"), "{md}");
    }
}
