//! `cargo xtask compare`: the paper's tables on our scenes.
//!
//! Runs every structure of `--accel all` (or `--accel`) on the scene, checks
//! that all agree with the first (brute force) on `events`, `curves` and
//! `faces_intersected` — a disagreement is printed loudly and the command exits
//! with code 1 — and prints, and writes to `OUT/report.md` with the raw figures
//! in `OUT/report.json`:
//! * Table 1: build time and memory per structure;
//! * Table 2: VE and EV tested faces and time per structure, with the rows the
//!   paper lacked: faces intersected, curves, tested/intersected, time per
//!   tested face and speed-up over brute force measured in the same run,
//!   and the perfect-culling row ([`crate::perfect`]): the bound on what any
//!   structure can gain;
//! * Table 3: the classes with constrained feature selection (EEE, EVn,
//!   EEEn): pyramid faces, tested faces and time per structure, with the same
//!   extra columns;
//! * the sweeps (on VE + EV) and the EEE tolerance sweep, and scaling.
//!
//! Each structure's VE + EV run (brute force's too) runs [`PLANAR_REPEATS`]
//! times (`--repeats N`) and its fastest run is the one reported; repeats that
//! differ in curves or counts are reported as a disagreement.

use penumbra::propagate::{Config, Report, RunResult, invariant_counts};
use penumbra::scene::{ClassSpec, EventClass, Scene};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// Options of the compare task.
#[derive(Debug, clap::Args)]
pub struct Options {
    /// The scene (default: scenes/interior.toml; with --quick scenes/cornell_box.toml).
    #[arg(long, value_name = "FILE")]
    pub scene: Option<PathBuf>,
    /// Structures: a spec (`kdop:k=6`, …) or `all`.
    #[arg(long, value_name = "SPEC", default_value = "all")]
    pub accel: String,
    /// Classes (default: what the scene calls for).
    #[arg(long, value_name = "LIST")]
    pub classes: Option<String>,
    /// Small and fast (for CI): the Cornell box, short sweeps.
    #[arg(long)]
    pub quick: bool,
    /// Output directory (default: target/compare).
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Worker threads (default: one per core).
    #[arg(long, value_name = "N", value_parser = at_least_one)]
    pub threads: Option<usize>,
    /// Every class through every structure, brute force in exact mode in
    /// the sweeps, and scaling up to 16 copies.
    #[arg(long)]
    pub full: bool,
    /// Instead of the comparison: the large scenes (the generated building
    /// and dense boxes, the interior mirrored up to 32×) through the default
    /// structure, written to large.md / large.json ([`crate::large`]).
    #[arg(long, conflicts_with_all = ["full", "quick", "scene", "accel"])]
    pub large: bool,
    /// With --large: how far VE and EV wedges are explored (`penumbra run
    /// --reach`; default `visible`, what a user of a large model runs).
    #[arg(long, value_enum, requires = "large")]
    pub reach: Option<penumbra_cli::ReachArg>,
    /// How many times each structure's planar run (VE, EV) is repeated; the
    /// fastest counts (default 3, 1 with --quick).
    #[arg(long, value_name = "N", value_parser = repeats_in_range)]
    pub repeats: Option<usize>,
}

/// How many times each structure's planar run (VE, EV) runs by default, brute
/// force's as every other: the run with the least VE + EV time is the one
/// reported (on this shared 2-core machine one wall time of a fifth of a second
/// moves by a third between runs a minute apart), and every repeat must give
/// the same curves and counts.
pub const PLANAR_REPEATS: usize = 3;

fn at_least_one(v: &str) -> Result<usize, String> {
    v.parse().ok().filter(|&n: &usize| n > 0).ok_or(format!("invalid `{v}` (at least 1)"))
}

fn repeats_in_range(v: &str) -> Result<usize, String> {
    v.parse().ok().filter(|n: &usize| (1..=100).contains(n)).ok_or(format!("invalid `{v}` (1 to 100)"))
}

#[cfg(test)]
impl Options {
    /// Parses the arguments after `compare` (as `cargo xtask compare` does).
    pub fn parse(args: &[String]) -> Result<Options, String> {
        crate::parse_task_args("compare", args)
    }
}

/// One structure's run.
pub struct Row {
    /// The spec it was built from.
    pub spec: String,
    /// Its report.
    pub report: Report,
    /// Its run (all classes computed for it).
    pub run: RunResult,
    /// Its run of the planar classes alone (VE, EV), reused by the sweeps and
    /// the scaling study for the same structure and parameters.
    pub planar: Option<RunResult>,
    /// `name:params` of the built structure (the sweeps' cache key).
    pub key: String,
}

/// Whether table 3 (EEE, EVn, EEEn) runs through `spec` by default: one
/// configuration per structure crate and plane test
/// ([`penumbra::structures::PER_CRATE`]) and the refined OBB tree. The other
/// parameter sets of `--accel all` (voxel resolutions 20 and 50, k = 14 and
/// 18) run VE and EV only; `--full` runs every class through all of them.
pub fn in_table3(spec: &str) -> bool {
    penumbra::structures::PER_CRATE.contains(&spec) || spec == "obb:refine=1"
}

/// `name:params` of a built structure.
pub fn key(a: &dyn penumbra::accel::Accelerator) -> String {
    format!("{}:{}", a.name(), a.params())
}

/// One run from two: the planar classes, then the selection classes (report
/// order is VE, EV, EEE, EVn, EEEn, so the curves stay in class order).
fn merge(a: Option<&RunResult>, b: Option<RunResult>) -> RunResult {
    let mut out = a.cloned().unwrap_or(RunResult {
        classes: Vec::new(),
        curves: Vec::new(),
        lights: Vec::new(),
        fallbacks: 0,
        threads: 0,
        reach: penumbra::propagate::Reach::Whole,
    });
    if let Some(b) = b {
        out.classes.extend(b.classes);
        out.curves.extend(b.curves);
        out.fallbacks += b.fallbacks;
        out.threads = b.threads;
    }
    out
}

/// A row's runs: the planar classes `repeats` times (the fastest kept),
/// then the selection classes once; the planar run alone, both merged, and
/// whether the repeats agreed.
fn planar_then_selection(
    repeats: usize,
    planar: &[EventClass],
    selection: &[EventClass],
    run_of: impl Fn(&[EventClass]) -> Result<RunResult, penumbra::propagate::PropagateError>,
) -> Result<(Option<RunResult>, RunResult, bool), penumbra::propagate::PropagateError> {
    let (planar_run, same) = if planar.is_empty() {
        (None, true)
    } else {
        let (best, same) = fastest(repeats, || run_of(planar))?;
        (Some(best), same)
    };
    let selection_run = (!selection.is_empty()).then(|| run_of(selection)).transpose()?;
    let merged = merge(planar_run.as_ref(), selection_run);
    Ok((planar_run, merged, same))
}

/// Why compare stopped: its exit code (2 usage, 4 scene, 7 run, 8 output)
/// and message.
struct Failure {
    code: i32,
    message: String,
}

impl Failure {
    fn new(code: i32, message: String) -> Failure {
        Failure { code, message }
    }
}

/// Runs the comparison; the exit code (0 agreeing, 1 disagreeing, else the
/// failure's, its message printed once here).
pub fn run(root: &Path, opts: &Options) -> i32 {
    match compare(root, opts) {
        Ok(code) => code,
        Err(f) => {
            eprintln!("error: {}", f.message);
            f.code
        }
    }
}

fn compare(root: &Path, opts: &Options) -> Result<i32, Failure> {
    if opts.large {
        let out = opts.out.clone().unwrap_or_else(|| root.join("target/compare"));
        let md = crate::large::run(root, opts, &out).map_err(|e| Failure::new(7, e))?;
        println!("{md}\nwrote {}", out.join("large.md").display());
        return Ok(0);
    }
    let scene_path = opts
        .scene
        .clone()
        .unwrap_or_else(|| root.join(if opts.quick { "scenes/cornell_box.toml" } else { "scenes/interior.toml" }));
    let out = opts.out.clone().unwrap_or_else(|| root.join("target/compare"));
    let scene = penumbra::scene::load(&scene_path).map_err(|e| Failure::new(4, e.to_string()))?;
    let classes: ClassSpec = match &opts.classes {
        Some(c) => c.parse().map_err(|e| Failure::new(2, format!("--classes: {e}")))?,
        None => scene.classes.clone(),
    };
    let cfg = Config { classes, threads: opts.threads, ..Config::default() };
    let mut specs = penumbra::structures::expand(&opts.accel);
    if specs.first().map(String::as_str) != Some("brute") {
        specs.insert(0, "brute".into());
    }
    let bar = penumbra_cli::progress_bar(true);
    // Wall time per phase, reported at the end (what the command costs).
    // Per phase: wall time and peak resident memory (the peak restarted at
    // each phase's start where the system allows).
    let mut phases: Vec<(&str, f64, Option<u64>)> = Vec::new();
    penumbra_cli::reset_peak_memory();
    let mut clock = std::time::Instant::now();
    let mut lap = |name: &'static str, phases: &mut Vec<(&str, f64, Option<u64>)>| {
        phases.push((name, clock.elapsed().as_secs_f64(), penumbra_cli::peak_memory()));
        penumbra_cli::reset_peak_memory();
        clock = std::time::Instant::now();
    };
    // The planar classes (VE, EV) and the selection classes run separately, so
    // the sweeps can reuse the planar runs (with their own fallback counts).
    let resolved =
        penumbra::propagate::resolve_classes(&scene, &cfg.classes).map_err(|e| Failure::new(2, e.to_string()))?;
    let (planar, selection): (Vec<EventClass>, Vec<EventClass>) =
        resolved.iter().partition(|c| matches!(c, EventClass::Ve | EventClass::Ev));
    let repeats = opts.repeats.unwrap_or(if opts.quick { 1 } else { PLANAR_REPEATS });
    let mut rows = Vec::new();
    // Structures whose repeated planar runs differed (a determinism defect).
    let mut unrepeatable: Vec<String> = Vec::new();
    for spec in &specs {
        let (accel, build) = penumbra_cli::build_accel(spec, &scene).map_err(|e| Failure::new(2, e.to_string()))?;
        bar.set_prefix(spec.clone());
        let tick = penumbra_cli::progress_to(&bar);
        // (Brute force records the faces each quadric event meets: the
        // perfect-culling row's shaft answers.)
        let record_faces = spec == "brute";
        let run_of = |classes: &[EventClass]| {
            let c = Config { classes: ClassSpec::List(classes.to_vec()), record_faces, ..cfg.clone() };
            penumbra::propagate::run(&scene, accel.as_ref(), &c, Some(&tick))
        };
        let with_selection = opts.full || opts.accel != "all" || in_table3(spec);
        let selected: &[EventClass] = if with_selection { &selection } else { &[] };
        let (planar_run, result, same) =
            planar_then_selection(repeats, &planar, selected, run_of).map_err(|e| Failure::new(7, e.to_string()))?;
        if !same {
            unrepeatable.push(spec.clone());
        }
        let report = Report::new(&scene, accel.as_ref(), build, cfg.mode, cfg.receivers, &result);
        rows.push(Row { spec: spec.clone(), report, run: result, planar: planar_run, key: key(accel.as_ref()) });
    }
    lap("structures × classes (tables 1–3)", &mut phases);
    // The bound on culling: every class through each query's exact
    // candidates, recorded by brute force (not timed as a structure's build).
    let perfect_misses;
    let perfect = {
        bar.set_prefix(PERFECT);
        let t0 = std::time::Instant::now();
        let pred = penumbra::geom::Predicates::new(cfg.mode);
        let fail = |e: penumbra::propagate::PropagateError| Failure::new(7, e.to_string());
        let wedge_classes = resolved.iter().filter(|c| matches!(c, EventClass::Ve | EventClass::Ev | EventClass::Evn));
        let wedges: Vec<_> = wedge_classes
            .map(|&c| penumbra::propagate::exact_candidates(&scene, c, &pred))
            .collect::<Result<_, _>>()
            .map_err(fail)?;
        let volumes: Vec<_> = selection
            .iter()
            .map(|&c| {
                let met =
                    rows[0].run.class(c).ok_or_else(|| Failure::new(7, format!("brute force did not run {c:?}")))?;
                penumbra::propagate::exact_volume_candidates(&scene, c, &pred, met).map_err(fail)
            })
            .collect::<Result<_, _>>()?;
        let accel = crate::perfect::Recorded::new(
            scene.triangles.len() as u32,
            wedges.into_iter().flatten(),
            volumes.into_iter().flatten(),
        );
        let build = t0.elapsed().as_secs_f64();
        let tick = penumbra_cli::progress_to(&bar);
        let run_of = |classes: &[EventClass]| {
            let c = Config { classes: ClassSpec::List(classes.to_vec()), ..cfg.clone() };
            penumbra::propagate::run(&scene, &accel, &c, Some(&tick))
        };
        let (planar_run, run, same) = planar_then_selection(repeats, &planar, &selection, run_of).map_err(fail)?;
        if !same {
            unrepeatable.push(PERFECT.into());
        }
        // (Every query is recorded: a miss would have cost a brute-force pass,
        // so the row would not be the bound it claims to be.)
        perfect_misses = accel.take_misses();
        if perfect_misses > 0 {
            eprintln!("*** {PERFECT}: {perfect_misses} queries were not recorded ***");
        }
        let report = Report::new(&scene, &accel, build, cfg.mode, cfg.receivers, &run);
        Some(Row { spec: PERFECT.into(), report, run, planar: planar_run, key: key(&accel) })
    };
    lap("perfect culling (recording and runs)", &mut phases);
    // Every class a structure computed must agree with brute force (which
    // computes them all).
    let base = invariant_counts(&rows[0].run);
    let bad: Vec<&str> = rows
        .iter()
        .chain(&perfect)
        .filter(|r| {
            invariant_counts(&r.run).iter().any(|(c, v)| base.get(c) != Some(v))
                || unrepeatable.contains(&r.spec)
                || (r.spec == PERFECT && perfect_misses > 0)
        })
        .map(|r| r.spec.as_str())
        .collect();
    let cache: std::collections::HashMap<&str, &RunResult> =
        rows.iter().filter_map(|r| Some((r.key.as_str(), r.planar.as_ref()?))).collect();
    // What accuracy costs in time, and scaling.
    let status = |what: &str| {
        bar.set_prefix(what.to_string());
        bar.set_message("");
        bar.tick();
    };
    // The structure sweeps and scaling measure the planar classes; the EEE
    // tolerance sweep the quadric class.
    let planar_cfg = Config { classes: ClassSpec::List(planar), ..cfg.clone() };
    let tolerance = if resolved.contains(&EventClass::Eee) {
        crate::sweeps::run_tolerance(&scene, &cfg, opts.quick, &status).map_err(|e| Failure::new(7, e.to_string()))?
    } else {
        Vec::new()
    };
    lap("EEE tolerance sweep", &mut phases);
    let cfg = planar_cfg;
    let sweep = crate::sweeps::run_sweeps(&scene, &cfg, opts.quick, opts.full, &cache, &status)
        .map_err(|e| Failure::new(7, e.to_string()))?;
    lap("structure and predicate sweeps", &mut phases);
    let scale = crate::sweeps::run_scaling(&scene, &cfg, opts.full, opts.quick, &cache, &status)
        .map_err(|e| Failure::new(7, e.to_string()))?;
    lap("scaling", &mut phases);
    // The discontinuity mesh against a uniform one, from a run of every
    // class the scene calls for through the default structure.
    status("mesh");
    let mesh = (|| {
        let (accel, _) = penumbra_cli::build_accel(penumbra::structures::DEFAULT, &scene).map_err(|e| e.to_string())?;
        let all = Config { classes: ClassSpec::List(resolved.clone()), ..cfg.clone() };
        let t0 = std::time::Instant::now();
        let r = penumbra::propagate::run(&scene, accel.as_ref(), &all, None).map_err(|e| e.to_string())?;
        let classes_seconds = t0.elapsed().as_secs_f64();
        crate::mesh_accuracy::run(&scene, accel.as_ref(), &r.curves, opts.quick, &out).map(|m| (m, classes_seconds))
    })();
    let (mesh, classes_seconds) = mesh.map_err(|e| Failure::new(7, format!("mesh: {e}")))?;
    lap("discontinuity mesh against uniform", &mut phases);
    // Several lights: the interior with a second ceiling panel, every class
    // through the default structure, the work per light.
    status("two lights");
    let two = if opts.scene.is_none() && !opts.quick {
        Some(two_lights(root, &cfg, &resolved).map_err(|e| Failure::new(7, format!("two lights: {e}")))?)
    } else {
        None
    };
    lap("two lights", &mut phases);
    // Threads: every class through the default structure at 1 and 2 threads.
    status("threads");
    let threads =
        thread_table(&scene, &cfg, &resolved, repeats).map_err(|e| Failure::new(7, format!("threads: {e}")))?;
    lap("threads", &mut phases);
    bar.finish_and_clear();
    let mut md = markdown(&scene.name, &rows, perfect.as_ref(), &bad, repeats);
    md.push_str(&crate::sweeps::sweep_tables(&sweep));
    md.push('\n');
    md.push_str(&crate::sweeps::tolerance_table(&tolerance));
    md.push('\n');
    md.push_str(&crate::sweeps::scaling_table(&scale));
    md.push('\n');
    md.push_str(&crate::mesh_accuracy::table(&mesh));
    if let Some(d) = mesh.rows.first() {
        let _ = writeln!(
            md,
            "\nThe whole job ({} threads): every class {classes_seconds:.2} s, the discontinuity mesh {:.2} s, its exact shading {:.2} s: {:.2} s.",
            cfg.threads.unwrap_or_else(rayon::current_num_threads),
            d.mesh_seconds,
            d.shading_seconds,
            classes_seconds + d.mesh_seconds + d.shading_seconds
        );
    }
    if let Some(t) = &two {
        md.push('\n');
        md.push_str(t);
    }
    md.push('\n');
    md.push_str(&threads.markdown());
    md.push_str(
        "\n## Run time of this command\n\n| phase | wall time [s] | peak resident memory [MB] |\n|---|---:|---:|\n",
    );
    let mb = |b: &Option<u64>| b.map_or("-".to_string(), |b| format!("{:.0}", b as f64 / 1e6));
    for (name, t, peak) in &phases {
        let _ = writeln!(md, "| {name} | {t:.1} | {} |", mb(peak));
    }
    let most = phases.iter().filter_map(|p| p.2).max();
    let _ = writeln!(md, "| total | {:.1} | {} |", phases.iter().map(|p| p.1).sum::<f64>(), mb(&most));
    print!("{md}");
    let json = serde_json::to_string_pretty(&serde_json::json!({
        "scene": scene.name,
        "agreement": bad.is_empty(),
        "disagreeing": bad,
        "runs": rows.iter().map(|r| serde_json::json!({"spec": r.spec, "report": r.report})).collect::<Vec<_>>(),
        "perfect": perfect.as_ref().map(|r| &r.report),
        "sweeps": sweep,
        "eee_tolerance": tolerance,
        "scaling": scale,
        "mesh": mesh,
        "threads": threads,
        "phases": phases
            .iter()
            .map(|(name, t, peak)| serde_json::json!({"phase": name, "seconds": t, "peak_resident_bytes": peak}))
            .collect::<Vec<_>>(),
    }))
    .expect("reports serialise");
    std::fs::create_dir_all(&out)
        .and_then(|_| std::fs::write(out.join("report.md"), &md))
        .and_then(|_| std::fs::write(out.join("report.json"), json))
        .map_err(|e| Failure::new(8, format!("{}: {e}", out.display())))?;
    match crate::sweeps::plots(&out, &sweep, &scale, &tolerance, &scene.name).and_then(|mut f| {
        Ok({
            f.extend(crate::mesh_accuracy::plots(&out, &mesh)?);
            f
        })
    }) {
        Ok(files) => eprintln!("wrote {}, report.json and plots {}", out.join("report.md").display(), files.join(", ")),
        Err(e) => return Err(Failure::new(8, format!("plots: {e}"))),
    }
    if !unrepeatable.is_empty() {
        eprintln!("\n*** NONDETERMINISM: repeated VE + EV runs differ for {} ***", unrepeatable.join(", "));
    }
    if !bad.is_empty() {
        eprintln!(
            "\n*** DISAGREEMENT: {} differ from brute force on events / curves / faces_intersected ***",
            bad.join(", ")
        );
        return Ok(1);
    }
    Ok(0)
}

/// Per class, its time at one and at two threads ([`thread_table`]).
#[derive(serde::Serialize)]
struct ThreadTable {
    structure: &'static str,
    /// `(class, seconds at 1 thread, seconds at 2 threads)`, then `all`.
    rows: Vec<(String, f64, f64)>,
    /// The curves and counts are the same at both thread counts.
    same: bool,
}

impl ThreadTable {
    fn markdown(&self) -> String {
        let mut s = format!(
            "## Threads\n\n`{}`, every class, 1 and 2 threads in this run (fastest of the repeats); efficiency = t₁ / (2 t₂). The same curves and counts at both: {}.\n\n| class | 1 thread [s] | 2 threads [s] | speed-up | efficiency |\n|---|---:|---:|---:|---:|\n",
            self.structure,
            if self.same { "yes" } else { "**no**" }
        );
        for (c, t1, t2) in &self.rows {
            let _ = writeln!(s, "| {c} | {t1:.3} | {t2:.3} | {:.2}× | {:.0} % |", t1 / t2, 50.0 * t1 / t2);
        }
        s
    }
}

/// Every class of `classes` through the default structure at 1 and at 2
/// threads, each the fastest of `repeats` runs (per class).
fn thread_table(scene: &Scene, cfg: &Config, classes: &[EventClass], repeats: usize) -> Result<ThreadTable, String> {
    let (accel, _) = penumbra_cli::build_accel(penumbra::structures::DEFAULT, scene).map_err(|e| e.to_string())?;
    let mut best: [Option<Vec<f64>>; 2] = [None, None];
    let mut results: Vec<RunResult> = Vec::new();
    for _ in 0..repeats.max(1) {
        for (k, n) in [1usize, 2].into_iter().enumerate() {
            let c = Config { classes: ClassSpec::List(classes.to_vec()), threads: Some(n), ..cfg.clone() };
            let t0 = std::time::Instant::now();
            let r = penumbra::propagate::run(scene, accel.as_ref(), &c, None).map_err(|e| e.to_string())?;
            let all = t0.elapsed().as_secs_f64();
            let mut times: Vec<f64> = r.classes.iter().map(|(_, st)| st.seconds).collect();
            times.push(all);
            best[k] = Some(match best[k].take() {
                None => times,
                Some(b) => b.iter().zip(&times).map(|(x, y)| x.min(*y)).collect(),
            });
            results.push(r);
        }
    }
    let same =
        results.windows(2).all(|w| w[0].curves == w[1].curves && invariant_counts(&w[0]) == invariant_counts(&w[1]));
    let names: Vec<String> =
        results[0].classes.iter().map(|(c, _)| c.name().to_string()).chain(["all".to_string()]).collect();
    let [Some(t1), Some(t2)] = best else { return Err("no run".into()) };
    let rows = names.into_iter().zip(t1.into_iter().zip(t2)).map(|(c, (a, b))| (c, a, b)).collect();
    Ok(ThreadTable { structure: penumbra::structures::DEFAULT, rows, same })
}

/// The VE + EV wall time of a planar run.
/// The two-light interior (`scenes/interior_two_lights.toml`): one run of
/// `classes` through the default structure, as a table of the work per light
/// (events, curves and time per class) and in all.
fn two_lights(root: &Path, cfg: &Config, classes: &[EventClass]) -> Result<String, String> {
    let scene = penumbra::scene::load(&root.join("scenes/interior_two_lights.toml")).map_err(|e| e.to_string())?;
    let (accel, _) = penumbra_cli::build_accel(penumbra::structures::DEFAULT, &scene).map_err(|e| e.to_string())?;
    let all = Config { classes: ClassSpec::List(classes.to_vec()), ..cfg.clone() };
    let t0 = std::time::Instant::now();
    let r = penumbra::propagate::run(&scene, accel.as_ref(), &all, None).map_err(|e| e.to_string())?;
    let seconds = t0.elapsed().as_secs_f64();
    let mut s = format!(
        "## Two lights\n\n`scenes/interior_two_lights.toml`: the interior with a second 1 × 1 ceiling panel, {} triangles, every class through `{}` in one run ({seconds:.2} s). Events / curves / seconds per light and class:\n\n| light |",
        scene.triangles.len(),
        penumbra::structures::DEFAULT
    );
    for c in classes {
        let _ = write!(s, " {} |", c.name());
    }
    s.push_str(" all [s] |\n|---|");
    for _ in classes {
        s.push_str("---:|");
    }
    s.push_str("---:|\n");
    let row = |name: &str, cl: &[(EventClass, penumbra::propagate::ClassStats)]| {
        let mut line = format!("| {name} |");
        for c in classes {
            match cl.iter().find(|(k, _)| k == c) {
                Some((_, st)) => {
                    let _ = write!(line, " {} / {} / {:.2} |", st.events, st.curves, st.seconds);
                }
                None => line.push_str(" – |"),
            }
        }
        let _ = writeln!(line, " {:.2} |", cl.iter().map(|(_, st)| st.seconds).sum::<f64>());
        line
    };
    for (k, l) in r.lights.iter().enumerate() {
        let name = match l.skipped {
            Some(why) => format!("{} (skipped: {why})", scene.light_names[k]),
            None => scene.light_names[k].clone(),
        };
        s.push_str(&row(&name, &l.classes));
    }
    s.push_str(&row("both", &r.classes));
    Ok(s)
}

fn planar_seconds(r: &RunResult) -> f64 {
    r.classes.iter().map(|(_, s)| s.seconds).sum()
}

/// The fastest of `repeats` runs, and whether all gave the same curves and
/// counts.
fn fastest(
    repeats: usize,
    run: impl Fn() -> Result<RunResult, penumbra::propagate::PropagateError>,
) -> Result<(RunResult, bool), penumbra::propagate::PropagateError> {
    let mut best = run()?;
    let mut same = true;
    for _ in 1..repeats {
        let r = run()?;
        same &= r.curves == best.curves && invariant_counts(&r) == invariant_counts(&best);
        if planar_seconds(&r) < planar_seconds(&best) {
            best = r;
        }
    }
    Ok((best, same))
}

/// The perfect-culling row's name ([`crate::perfect`]).
pub const PERFECT: &str = "perfect culling";

/// `x / n` with `digits` decimals, `-` when `n` is 0 (a class with no
/// intersected or no tested face has no such ratio).
fn per(x: f64, n: u64, digits: usize) -> String {
    if n == 0 { "-".into() } else { format!("{:.digits$}", x / n as f64) }
}

fn class<'a>(r: &'a Report, name: &str) -> Option<&'a penumbra::propagate::ClassStats> {
    r.classes.0.iter().find(|(n, _)| n == name).map(|(_, c)| c)
}

/// The Markdown report.
pub fn markdown(scene: &str, rows: &[Row], perfect: Option<&Row>, bad: &[&str], repeats: usize) -> String {
    let mut s = String::new();
    let r0 = &rows[0].report;
    let _ = writeln!(
        s,
        "# penumbra compare — scene `{scene}`\n\n{} triangles, {} silhouette edges, light with {} vertices; predicates {}, {} threads.\n",
        r0.scene.triangles, r0.scene.silhouette_edges, r0.scene.light_vertices, r0.predicates, r0.threads
    );
    let _ = writeln!(
        s,
        "Agreement with brute force on events, curves and faces_intersected: **{}**\n",
        if bad.is_empty() { "all structures agree".to_string() } else { format!("DISAGREEMENT: {}", bad.join(", ")) }
    );
    let _ = writeln!(s, "Common to all structures (the paper's \"numbers common for all algorithms\"):\n");
    let _ = writeln!(s, "| class | events | curves | faces intersected |\n|---|---:|---:|---:|");
    for (name, c) in &r0.classes.0 {
        let _ = writeln!(s, "| {name} | {} | {} | {} |", c.events, c.curves, c.faces_intersected);
    }
    let _ = writeln!(s, "\n## Table 1: memory and build time\n\n| method | memory [kB] | build [s] |\n|---|---:|---:|");
    for r in rows {
        let _ = writeln!(
            s,
            "| {} | {:.1} | {:.4} |",
            r.spec,
            r.report.accel.memory_bytes as f64 / 1024.0,
            r.report.accel.build_seconds
        );
    }
    let brute: Vec<f64> = ["VE", "EV"].iter().map(|c| class(r0, c).map(|x| x.seconds).unwrap_or(f64::NAN)).collect();
    let _ = writeln!(s, "\n## Table 2: VE and EV events\n");
    if repeats > 1 {
        let _ = writeln!(
            s,
            "Each structure's VE + EV run ran {repeats} times (brute force's too); the times are those of its fastest run.\n"
        );
    }
    for (ci, cname) in ["VE", "EV"].iter().enumerate() {
        if class(r0, cname).is_none() {
            continue;
        }
        let _ = writeln!(
            s,
            "### {cname}\n\n| method | tested faces | time [s] | tested / intersected | time per tested face [µs] | speed-up over brute |\n|---|---:|---:|---:|---:|---:|"
        );
        for r in rows.iter().chain(perfect) {
            if let Some(c) = class(&r.report, cname) {
                let _ = writeln!(
                    s,
                    "| {} | {} | {:.3} | {} | {} | {:.1}× |",
                    r.spec,
                    c.faces_tested,
                    c.seconds,
                    per(c.faces_tested as f64, c.faces_intersected, 2),
                    per(1e6 * c.seconds, c.faces_tested, 3),
                    brute[ci] / c.seconds
                );
            }
        }
        s.push('\n');
    }
    let selected: Vec<&str> = ["EEE", "EVn", "EEEn"].into_iter().filter(|c| class(r0, c).is_some()).collect();
    if !selected.is_empty() {
        let _ = writeln!(
            s,
            "## Table 3: events with constrained feature selection
"
        );
        for cname in &selected {
            let brute = class(r0, cname).map(|x| x.seconds).unwrap_or(f64::NAN);
            let _ = writeln!(
                s,
                "### {cname}\n\n| method | pyramid faces | tested faces | time [s] | tested / intersected | time per tested face [µs] | speed-up over brute |\n|---|---:|---:|---:|---:|---:|---:|"
            );
            for r in rows.iter().chain(perfect) {
                if let Some(c) = class(&r.report, cname) {
                    let _ = writeln!(
                        s,
                        "| {} | {} | {} | {:.3} | {} | {} | {:.1}× |",
                        r.spec,
                        c.pyramid_faces.unwrap_or(0),
                        c.faces_tested,
                        c.seconds,
                        per(c.faces_tested as f64, c.faces_intersected, 2),
                        per(1e6 * c.seconds, c.faces_tested, 3),
                        brute / c.seconds
                    );
                }
            }
            s.push('\n');
        }
    }
    let every = |r: &Report| r.classes.0.iter().map(|(_, c)| c.seconds).sum::<f64>();
    // (Among the structures that computed every class brute force did.)
    let complete = |r: &&Row| r.report.classes.0.len() == r0.classes.0.len();
    if let Some(b) = rows.iter().skip(1).filter(complete).min_by(|a, b| every(&a.report).total_cmp(&every(&b.report))) {
        let names: Vec<&str> = r0.classes.0.iter().map(|(n, _)| n.as_str()).collect();
        let _ = writeln!(
            s,
            "Fastest structure for all computed classes ({}): `{}`, {:.3} s, {:.1}× brute force ({:.3} s) in this run.\n",
            names.join(" + "),
            b.spec,
            every(&b.report),
            every(r0) / every(&b.report),
            every(r0)
        );
    }
    let total = |r: &Report| ["VE", "EV"].iter().filter_map(|c| class(r, c)).map(|c| c.seconds).sum::<f64>();
    let best = rows.iter().skip(1).min_by(|a, b| total(&a.report).total_cmp(&total(&b.report)));
    if let Some(b) = best {
        let _ = writeln!(
            s,
            "Fastest structure for VE + EV: `{}`, {:.3} s, {:.1}× brute force ({:.3} s) in this run.\n",
            b.spec,
            total(&b.report),
            total(r0) / total(&b.report),
            total(r0)
        );
    }
    if let Some(p) = perfect {
        s.push_str(&perfect_table(rows, p));
        let _ = writeln!(
            s,
            "Perfect culling — the driver through each query's exact candidates, recorded by brute force beforehand \
             (no structure tests fewer faces or spends less on its query): VE + EV {:.3} s, {:.1}× brute force. \
             That is the most any structure can gain with this exact test and visibility sweep{}.\n",
            total(&p.report),
            total(r0) / total(&p.report),
            best.map(|b| format!("; the fastest structure takes {:.2}× its time", total(&b.report) / total(&p.report)))
                .unwrap_or_default()
        );
    }
    s
}

/// Per class, the gap to perfect culling: the perfect row's tested faces per
/// face intersected and time, against the structure fastest on that class
/// (brute force aside) in the same run.
fn perfect_table(rows: &[Row], p: &Row) -> String {
    let mut s = String::from(
        "## Gap to perfect culling\n\nPer class, the perfect row against the structure fastest on that class in this run \
         (its time includes its selection queries; the perfect row's selection returns one face per edge an event needs).\n\n\
         | class | perfect: tested / intersected | perfect [s] | fastest structure | its tested / intersected | its time / perfect |\n\
         |---|---:|---:|---|---:|---:|\n",
    );
    for (name, pc) in &p.report.classes.0 {
        let best = rows
            .iter()
            .skip(1)
            .filter_map(|r| Some((r, class(&r.report, name)?)))
            .min_by(|a, b| a.1.seconds.total_cmp(&b.1.seconds));
        let Some((r, c)) = best else { continue };
        let _ = writeln!(
            s,
            "| {name} | {} | {:.3} | `{}` | {} | {:.2}× |",
            per(pc.faces_tested as f64, pc.faces_intersected, 2),
            pc.seconds,
            r.spec,
            per(c.faces_tested as f64, c.faces_intersected, 2),
            c.seconds / pc.seconds
        );
    }
    s.push('\n');
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(args: &[&str]) -> Result<Options, String> {
        Options::parse(&args.iter().map(|s| s.to_string()).collect::<Vec<_>>())
    }

    #[test]
    fn repeats_are_parsed_and_bad_values_named() {
        assert_eq!(parse(&[]).unwrap().repeats, None);
        assert_eq!(parse(&["--repeats", "5"]).unwrap().repeats, Some(5));
        for bad in ["0", "101", "x"] {
            let e = parse(&["--repeats", bad]).unwrap_err();
            assert!(e.contains("--repeats") && e.contains(&format!("`{bad}`")), "{e}");
        }
        assert!(parse(&["--repeats"]).unwrap_err().contains("--repeats"));
        assert!(parse(&["--threads", "0"]).unwrap_err().contains("--threads"));
        assert!(parse(&["--fast"]).unwrap_err().contains("'--fast'"));
        assert!(parse(&["--quick", "--threads", "2"]).unwrap().quick);
    }
}
