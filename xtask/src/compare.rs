//! `cargo xtask compare`: runs the propagation on the default scene and prints
//! the statistics table; writes `report.md` and `report.json`.

use penumbra::propagate::{Config, Report};
use std::path::{Path, PathBuf};

/// Usage text.
pub const USAGE: &str = "cargo xtask compare [--scene FILE] [--quick] [--out DIR]";

/// Options of the compare task.
#[derive(Debug)]
pub struct Options {
    /// The scene (default: scenes/interior.toml).
    pub scene: Option<PathBuf>,
    /// Small and fast (for CI).
    pub quick: bool,
    /// Output directory (default: target/compare).
    pub out: Option<PathBuf>,
}

impl Options {
    /// Parses the arguments after `compare`.
    pub fn parse(args: &[String]) -> Result<Options, String> {
        let mut o = Options { scene: None, quick: false, out: None };
        let mut it = args.iter();
        while let Some(a) = it.next() {
            match a.as_str() {
                "--quick" => o.quick = true,
                "--scene" => o.scene = Some(it.next().ok_or("--scene needs a file")?.into()),
                "--out" => o.out = Some(it.next().ok_or("--out needs a directory")?.into()),
                other => return Err(format!("unknown option `{other}`")),
            }
        }
        Ok(o)
    }
}

/// Runs the task; returns the exit code.
pub fn run(root: &Path, opts: &Options) -> i32 {
    let scene_path = opts
        .scene
        .clone()
        .unwrap_or_else(|| root.join(if opts.quick { "scenes/cornell_box.toml" } else { "scenes/interior.toml" }));
    let out = opts.out.clone().unwrap_or_else(|| root.join("target/compare"));
    let scene = match penumbra::scene::load(&scene_path) {
        Ok(s) => s,
        Err(e) => {
            eprintln!("error: {e}");
            return 4;
        }
    };
    let (accel, build) = match penumbra_cli::build_accel("brute", &scene) {
        Ok(x) => x,
        Err(e) => {
            eprintln!("error: {e}");
            return 2;
        }
    };
    let cfg = Config::default();
    let bar = indicatif::ProgressBar::new(0);
    bar.set_style(
        indicatif::ProgressStyle::with_template("{msg:>4} [{bar:40}] {pos}/{len} events ({eta})")
            .expect("valid template")
            .progress_chars("=> "),
    );
    let tick = |p: penumbra::propagate::Progress| match p {
        penumbra::propagate::Progress::Start(c, n) => {
            bar.set_message(c.name());
            bar.set_length(n);
            bar.set_position(0);
        }
        penumbra::propagate::Progress::Tick => bar.inc(1),
    };
    let result = match penumbra::propagate::run(&scene, accel.as_ref(), &cfg, Some(&tick)) {
        Ok(r) => r,
        Err(e) => {
            eprintln!("error: {e}");
            return 7;
        }
    };
    bar.finish_and_clear();
    let report = Report::new(&scene, accel.as_ref(), build, cfg.mode, cfg.receivers, &result);
    let md = markdown(&report);
    print!("{md}");
    if let Err(e) = std::fs::create_dir_all(&out)
        .and_then(|_| std::fs::write(out.join("report.md"), &md))
        .and_then(|_| std::fs::write(out.join("report.json"), report.to_json()))
    {
        eprintln!("error: {}: {e}", out.display());
        return 8;
    }
    eprintln!("wrote {}", out.join("report.md").display());
    0
}

fn markdown(r: &Report) -> String {
    let mut s = format!(
        "# penumbra compare — scene `{}` ({} triangles, {} silhouette edges)\n\n",
        r.scene.name, r.scene.triangles, r.scene.silhouette_edges
    );
    s.push_str("## Table 2: VE and EV events\n\n| method | class | events | curves | faces_intersected | faces_tested | tested/intersected | time [s] |\n|---|---|---:|---:|---:|---:|---:|---:|\n");
    for (name, c) in &r.classes.0 {
        s.push_str(&format!(
            "| {} | {} | {} | {} | {} | {} | {:.2} | {:.3} |\n",
            r.accel.name,
            name,
            c.events,
            c.curves,
            c.faces_intersected,
            c.faces_tested,
            c.faces_tested as f64 / c.faces_intersected.max(1) as f64,
            c.seconds
        ));
    }
    s
}
