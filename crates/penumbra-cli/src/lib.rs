//! # penumbra-cli
//!
//! The library half of the `penumbra` binary: argument types, the run
//! command, table and file output, and the mapping from errors to exit codes.
//! Depends on every library crate; nothing depends on it.

pub mod memory;

use clap::{Parser, Subcommand};
use penumbra_accel::Accelerator;
use penumbra_geom::Mode;
use penumbra_propagate::{Config, Curve, Progress, Report, RunResult};
use penumbra_scene::{ClassSpec, Receivers, Scene, SceneError};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Discontinuity meshing: shadow-boundary curves of an area light.
#[derive(Parser, Debug)]
#[command(name = "penumbra", version, about)]
pub struct Cli {
    /// The command.
    #[command(subcommand)]
    pub command: Command,
}

/// Subcommands.
#[derive(Subcommand, Debug)]
pub enum Command {
    /// Compute the discontinuity curves of a scene and print statistics.
    Run(RunArgs),
}

/// The structure `penumbra run` uses without `--accel`.
pub const DEFAULT_ACCEL: &str = penumbra::structures::DEFAULT;

/// Arguments of `penumbra run`.
#[derive(clap::Args, Debug)]
pub struct RunArgs {
    /// A scene manifest (.toml) or an OBJ file with an object or group named `light`.
    pub scene: PathBuf,
    /// Acceleration structure `NAME[:k=v,...]` (brute, voxel:res=N, octree:max_faces=N,min_size=F,test=conservative|tight,
    /// kdop:k=6|14|18|26,leaf=N,test=exact|wrap, obb:leaf=N, bsp; each also refine=0|1|wedge), or `all`. The default
    /// takes the fewest instructions for all five classes on the generated interior; every structure gives the same
    /// events, curves and intersected faces as `brute`, the reference.
    #[arg(long, default_value = DEFAULT_ACCEL)]
    pub accel: String,
    /// Event classes: `auto` (what each light can cast), `all`, or a comma-separated list such as `ve,ev`
    /// (default: the manifest's, else auto).
    #[arg(long, value_enum, value_delimiter = ',')]
    pub classes: Option<Vec<ClassArg>>,
    /// Predicate mode.
    #[arg(long, value_enum, default_value_t = PredicateArg::Fast)]
    pub predicates: PredicateArg,
    /// Receivers (default: the manifest's, else facing).
    #[arg(long, value_enum)]
    pub receivers: Option<ReceiversArg>,
    /// Worker threads (default: one per core).
    #[arg(long)]
    pub threads: Option<usize>,
    /// EEE and EEEn visibility refinement: parameter tolerance (t in [0, 1] on the
    /// light edge, for EEEn on the parameter scene edge) to which every change of
    /// the visible face is located.
    #[arg(long, default_value_t = penumbra_propagate::DEFAULT_EEE_TOLERANCE)]
    pub eee_tolerance: f64,
    /// How far VE and EV wedges are explored: `whole` (every face they meet is
    /// tested and counted in `faces_intersected`) or `visible` (outwards in
    /// growing reaches, stopping where the faces found settle every critical
    /// line: the same curves, faster on large scenes; `faces_intersected`
    /// then counts only the faces met in the reach that settled each event).
    #[arg(long, value_enum, default_value_t = ReachArg::Whole)]
    pub reach: ReachArg,
    /// Write the statistics as JSON to this file.
    #[arg(long)]
    pub json: Option<PathBuf>,
    /// Write the curves to this file: `.json` for a list of curves (class,
    /// event, generating features, face, input face and object, end
    /// parameters and points, the exact arc of a conic), anything else as OBJ
    /// polylines (`l` elements).
    #[arg(long)]
    pub curves: Option<PathBuf>,
    /// Write the discontinuity mesh of every face, lit at its vertices, to this
    /// file: `.ply` (schema in the README) or `.obj` (vertex colours).
    #[arg(long)]
    pub mesh: Option<PathBuf>,
    /// PLY encoding of `--mesh`.
    #[arg(long, value_enum, default_value_t = MeshFormat::Binary)]
    pub mesh_format: MeshFormat,
    /// Render the lit mesh to this PNG file (camera: the manifest's `[camera]`,
    /// else one framing the scene).
    #[arg(long)]
    pub image: Option<PathBuf>,
    /// Draw the curves over the picture, a colour per class (VE red, EV green,
    /// EEE blue, EVn orange, EEEn magenta).
    #[arg(long)]
    pub image_curves: bool,
    /// Lighting of the mesh vertices: `exact` (the backprojection), `none`, or
    /// `mc:N` (Monte Carlo with N light samples per vertex, the reference).
    #[arg(long, default_value = "exact")]
    pub shading: String,
    /// Refine the mesh so no edge is longer than this fraction of the scene
    /// diagonal (with `--min-angle`); off by default.
    #[arg(long)]
    pub max_edge: Option<f64>,
    /// Smallest angle of refined triangles, in degrees (with `--max-edge`).
    #[arg(long, default_value_t = 20.0)]
    pub min_angle: f64,
    /// Conic arcs (EEE, EEEn) are flattened within this fraction of the scene
    /// diagonal, in `--curves` and `--mesh`.
    #[arg(long, default_value_t = OBJ_ARC_TOLERANCE)]
    pub arc_tolerance: f64,
    /// Stop with an error naming the phase (exit code 10) once the resident
    /// memory passes this size (`8G`, `512M`; default: 85 % of the machine's
    /// or control group's memory).
    #[arg(long, value_name = "SIZE", value_parser = memory::parse_size)]
    pub max_memory: Option<u64>,
}

/// PLY encodings of `--mesh`.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum MeshFormat {
    /// Binary little-endian.
    Binary,
    /// ASCII.
    Ascii,
}

/// How mesh vertices are lit.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Shading {
    /// The exactly visible part of the light (backprojection).
    Exact,
    /// Not lit.
    None,
    /// Monte Carlo with this many light samples per vertex.
    MonteCarlo(usize),
}

impl std::str::FromStr for Shading {
    type Err = String;
    fn from_str(s: &str) -> Result<Shading, String> {
        match s {
            "exact" => Ok(Shading::Exact),
            "none" => Ok(Shading::None),
            _ => match s.strip_prefix("mc:").map(str::parse::<usize>) {
                Some(Ok(n)) if n >= 1 => Ok(Shading::MonteCarlo(n)),
                _ => Err(format!("--shading: expected `exact`, `none` or `mc:N` with N ≥ 1, got `{s}`")),
            },
        }
    }
}

/// What `--mesh` / `--image` built, for the summary line.
#[derive(Clone, Debug)]
pub struct MeshSummary {
    /// Vertices.
    pub vertices: usize,
    /// Triangles.
    pub triangles: usize,
    /// What the triangulation did.
    pub stats: penumbra_mesh::MeshStats,
    /// Seconds to build the mesh.
    pub mesh_seconds: f64,
    /// Seconds to light it (0 without shading).
    pub shading_seconds: f64,
    /// Lighting evaluations (vertices and triangle centroids).
    pub evaluations: u64,
    /// Occluder candidates over all evaluations.
    pub candidates: u64,
}

impl MeshSummary {
    /// One line for the terminal.
    pub fn line(&self) -> String {
        let rate = if self.shading_seconds > 0.0 { self.evaluations as f64 / self.shading_seconds } else { 0.0 };
        let per = if self.evaluations > 0 { self.candidates as f64 / self.evaluations as f64 } else { 0.0 };
        let shading = if self.evaluations == 0 {
            "unshaded".to_string()
        } else {
            format!(
                "shading: {} evaluations in {:.3} s ({rate:.0} per second, {per:.1} occluder candidates each)",
                self.evaluations, self.shading_seconds
            )
        };
        let s = &self.stats;
        let d0 = if s.d0_copies > 0 { format!(", {} vertex copies on D0 lines", s.d0_copies) } else { String::new() };
        let bad = s.untraced + s.fallback_faces + s.border_splits;
        let bad = if bad > 0 {
            format!(
                "; {} curve pieces untraced, {} faces meshed without their curves, {} unshared border points",
                s.untraced, s.fallback_faces, s.border_splits
            )
        } else {
            String::new()
        };
        format!(
            "mesh: {} vertices, {} triangles ({} faces with curves, {} crossings, {} refinement vertices{d0}) in {:.3} s; \
             {shading}{bad}\n",
            self.vertices, self.triangles, s.faces_with_curves, s.crossings, s.refinement_vertices, self.mesh_seconds,
        )
    }
}

/// Everything that ends a CLI run unsuccessfully, with its exit code.
#[derive(Debug)]
pub enum CliError {
    /// Bad flag value.
    Usage(String),
    /// Scene loading failed.
    Scene(SceneError),
    /// The run could not start.
    Run(String),
    /// Structures disagreed on events, curves or faces_intersected.
    Disagree(Vec<String>),
    /// An output file could not be written.
    Output(PathBuf, std::io::Error),
    /// The mesh could not be built or lit.
    Mesh(penumbra_mesh::MeshError),
}

impl CliError {
    /// The process exit code: 2 usage, 3 unreadable file, 4 malformed OBJ or
    /// manifest, 5 bad light, 6 bad geometry (empty, non-finite, out of range),
    /// 7 run error, 8 output error, 9 structures disagree (10, a memory limit
    /// passed, is the guard's: [`memory::EXIT_MEMORY`]).
    pub fn exit_code(&self) -> i32 {
        match self {
            CliError::Usage(_) => 2,
            CliError::Scene(e) => match e {
                SceneError::Io { .. } | SceneError::UnsupportedFile { .. } => 3,
                SceneError::ObjParse { .. } | SceneError::Manifest { .. } => 4,
                SceneError::NoLight { .. } | SceneError::Light { .. } => 5,
                SceneError::NonFinite { .. } | SceneError::OutOfRange { .. } | SceneError::EmptyScene { .. } => 6,
                // (A kind of load error added later: a malformed input.)
                _ => 4,
            },
            CliError::Run(_) | CliError::Mesh(_) => 7,
            CliError::Disagree(_) => 9,
            CliError::Output(..) => 8,
        }
    }
}

impl std::fmt::Display for CliError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            CliError::Usage(m) => write!(f, "{m}"),
            CliError::Scene(e) => write!(f, "{e}"),
            CliError::Run(m) => write!(f, "{m}"),
            CliError::Disagree(v) => {
                write!(f, "DISAGREEMENT with the first structure on events/curves/faces_intersected: {}", v.join(", "))
            }
            CliError::Output(p, e) => write!(f, "{}: cannot write: {e}", p.display()),
            CliError::Mesh(e) => write!(f, "mesh: {e}"),
        }
    }
}

/// Builds the accelerator named by `spec` (`NAME[:k=v,...]`) over the scene's triangles.
pub fn build_accel(spec: &str, scene: &Scene) -> Result<(Box<dyn Accelerator>, f64), CliError> {
    let tris = scene.triangle_positions();
    let t0 = Instant::now();
    let a = penumbra::structures::build(spec, &tris).map_err(CliError::Usage)?;
    Ok((a, t0.elapsed().as_secs_f64()))
}

/// The progress bar of event runs, on stderr (indicatif hides it when stderr
/// is not a terminal; `show = false` hides it always).
pub fn progress_bar(show: bool) -> indicatif::ProgressBar {
    let target = if show { indicatif::ProgressDrawTarget::stderr() } else { indicatif::ProgressDrawTarget::hidden() };
    let bar = indicatif::ProgressBar::with_draw_target(None, target);
    bar.set_style(
        indicatif::ProgressStyle::with_template("{prefix:>24} {msg:>4} [{bar:30}] {pos}/{len} events ({eta})")
            .expect("valid template")
            .progress_chars("=> "),
    );
    bar
}

/// A run's progress callback that drives `bar`.
pub fn progress_to(bar: &indicatif::ProgressBar) -> impl Fn(Progress) + Sync + '_ {
    move |p| match p {
        Progress::Start(c, n) => {
            bar.set_message(c.name());
            bar.set_length(n);
            bar.set_position(0);
        }
        Progress::Enumerate(c) => {
            bar.set_message(c.name());
            bar.set_length(0);
            bar.set_position(0);
        }
        Progress::Tick => bar.inc(1),
        _ => {}
    }
}

/// The process's peak resident memory in bytes since it started or since
/// the last [`reset_peak_memory`] (Linux: `VmHWM` of `/proc/self/status`;
/// `None` where that is not available).
pub fn peak_memory() -> Option<u64> {
    memory::status_kb("VmHWM:").map(|kb| kb * 1024)
}

/// Starts a new peak for [`peak_memory`] at the current resident size
/// (Linux: `5` to `/proc/self/clear_refs`); `false` where it cannot.
pub fn reset_peak_memory() -> bool {
    std::fs::write("/proc/self/clear_refs", "5").is_ok()
}

/// Writes `bytes` to `path` atomically: a temporary file beside it, then a rename.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), CliError> {
    let err = |e| CliError::Output(path.to_path_buf(), e);
    let dir = path.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
    let name = path.file_name().ok_or_else(|| err(std::io::Error::other("not a file name")))?;
    let tmp = dir.join(format!(".{}.tmp{}", name.to_string_lossy(), std::process::id()));
    let res = (|| {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
        std::fs::rename(&tmp, path)
    })();
    if res.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    res.map_err(err)
}

/// Chordal tolerance of conic curves in OBJ output, relative to the scene diagonal.
pub const OBJ_ARC_TOLERANCE: f64 = 1e-4;

/// The curves as an OBJ file of polylines, one group per class. Segments are
/// written as two points; conic arcs (EEE) as polylines whose chords stay
/// within `arc_tolerance` × the scene diagonal of the exact arc (at most
/// 65 points each; [`OBJ_ARC_TOLERANCE`] by default). A comment before each
/// curve names its event and its receiving face, also by its index in the
/// input file (`source_face`).
pub fn curves_obj(scene: &Scene, curves: &[Curve], arc_tolerance: f64) -> String {
    let (lo, hi) = scene.bounds();
    let tol = arc_tolerance * (hi - lo).length();
    let mut s = format!(
        "# penumbra discontinuity curves of {}\n# {} curves; conic arcs as polylines within {:e} of the exact arc\n",
        scene.name,
        curves.len(),
        tol
    );
    let mut last = None;
    let mut next = 1usize;
    for (i, c) in curves.iter().enumerate() {
        if last != Some(c.class) {
            s.push_str(&format!("g {}\n", c.class.name()));
            last = Some(c.class);
        }
        // Which event cast it and which input face (and object) receives it.
        let (source, object) = source_of(scene, c.face);
        s.push_str(&format!("# curve {i}: event {}, face {}, source_face {source}", c.event, c.face));
        if !object.is_empty() {
            s.push_str(&format!(", object {object}"));
        }
        s.push('\n');
        let pts = match &c.arc {
            Some(arc) => arc.polyline(c.u[0], c.u[1], tol, 65),
            None => c.points.to_vec(),
        };
        for p in &pts {
            s.push_str(&format!("v {:.17e} {:.17e} {:.17e}\n", p.x, p.y, p.z));
        }
        s.push('l');
        for k in 0..pts.len() {
            s.push_str(&format!(" {}", next + k));
        }
        s.push('\n');
        next += pts.len();
    }
    s
}

/// A face's index in the input file and its `o`/`g` name (empty when unnamed).
fn source_of(scene: &Scene, face: u32) -> (u32, &str) {
    let f = face as usize;
    let object = scene.objects.get(f).and_then(|&o| scene.object_names.get(o as usize));
    (scene.source_faces.get(f).copied().unwrap_or(face), object.map_or("", |s| s.as_str()))
}

/// The curves as JSON: `{"scene": NAME, "curves": [...]}`, each curve as
/// `Curve` serialises (class, event, generators, face, u, points, arc) plus
/// `source_face` (its face's index in the input file) and `object` (that
/// face's `o`/`g` name).
pub fn curves_json(scene: &Scene, curves: &[Curve]) -> String {
    let list: Vec<serde_json::Value> = curves
        .iter()
        .map(|c| {
            let mut v = serde_json::to_value(c).expect("curves serialise");
            let (source, object) = source_of(scene, c.face);
            v["source_face"] = source.into();
            v["object"] = object.into();
            v
        })
        .collect();
    let doc = serde_json::json!({ "scene": scene.name, "curves": list });
    serde_json::to_string_pretty(&doc).expect("curves serialise")
}

/// The statistics as a readable table.
pub fn table(report: &Report) -> String {
    let mut s = format!(
        "scene {}: {} triangles ({} dropped), {} with {} vertices, {} silhouette edges\naccel {}{} built in {:.3} s, {} bytes; predicates {}; {} threads; receivers {}; {} filter fallbacks\n\n",
        report.scene.name,
        report.scene.triangles,
        report.scene.dropped_triangles,
        if report.lights.len() > 1 { format!("{} lights, the first", report.lights.len()) } else { "light".into() },
        report.scene.light_vertices,
        report.scene.silhouette_edges,
        report.accel.name,
        if report.accel.params.is_empty() { String::new() } else { format!(" [{}]", report.accel.params) },
        report.accel.build_seconds,
        report.accel.memory_bytes,
        report.predicates,
        report.threads,
        report.receivers,
        report.fallbacks,
    );
    s.push_str(&format!(
        "{:<6} {:>10} {:>10} {:>18} {:>14} {:>10} {:>14} {:>10} {:>10}\n",
        "class",
        "events",
        "curves",
        "faces_intersected",
        "faces_tested",
        "tested/int",
        "pyramid_faces",
        "degenerate",
        "seconds"
    ));
    for (name, c) in &report.classes.0 {
        let pyr = c.pyramid_faces.map_or_else(|| "-".to_string(), |p| p.to_string());
        s.push_str(&format!(
            "{:<6} {:>10} {:>10} {:>18} {:>14} {:>10} {:>14} {:>10} {:>10.3}\n",
            name,
            c.events,
            c.curves,
            c.faces_intersected,
            c.faces_tested,
            tested_per_intersected(c),
            pyr,
            c.degenerate,
            c.seconds
        ));
    }
    s.push_str("\nskipped:\n");
    for (name, c) in &report.classes.0 {
        let parts: Vec<String> = c.skipped.iter().map(|(k, v)| format!("{k}={v}")).collect();
        s.push_str(&format!("  {:<6} {}\n", name, if parts.is_empty() { "-".into() } else { parts.join(", ") }));
    }
    // With several lights, the work per light (the table above is their sum).
    if report.lights.len() > 1 {
        s.push_str(&format!("\n{} lights (the classes above are their sum):\n", report.lights.len()));
        for (k, l) in report.lights.iter().enumerate() {
            let work: Vec<String> =
                l.classes.0.iter().map(|(n, c)| format!("{n} {}/{}/{:.3}s", c.events, c.curves, c.seconds)).collect();
            let what = match &l.skipped {
                Some(r) => format!("skipped: {r}"),
                None => format!("events/curves/time {}", work.join(", ")),
            };
            s.push_str(&format!("  {k}: {} ({} vertices, radiance {}): {what}\n", l.name, l.vertices, l.radiance));
        }
    }
    s
}

/// `faces_tested / faces_intersected` to two decimals, `-` when no face was
/// intersected (the ratio is undefined).
fn tested_per_intersected(c: &penumbra_propagate::ClassStats) -> String {
    if c.faces_intersected == 0 {
        "-".into()
    } else {
        format!("{:.2}", c.faces_tested as f64 / c.faces_intersected as f64)
    }
}

/// One structure's run.
pub struct Outcome {
    /// The report.
    pub report: Report,
    /// The run (curves).
    pub result: RunResult,
}

/// The comparison table of several structures: one row each.
pub fn accel_table(outcomes: &[Outcome]) -> String {
    // The classes of the runs, in report order.
    let classes: Vec<String> =
        outcomes.first().map(|o| o.report.classes.0.iter().map(|(n, _)| n.clone()).collect()).unwrap_or_default();
    let width =
        outcomes.iter().map(|o| o.report.accel.name.len() + o.report.accel.params.len() + 1).max().unwrap_or(5).max(5);
    let mut s = format!("{:<width$} {:>9} {:>11}", "accel", "build [s]", "memory [B]");
    for c in &classes {
        let sel =
            if c.starts_with('E') && c.len() > 2 { format!(" {:>12}", format!("{c} pyramid")) } else { String::new() };
        s.push_str(&format!("{sel} {:>12} {:>8} {:>8}", format!("{c} tested"), format!("{c} t/i"), format!("{c} [s]")));
    }
    s.push('\n');
    for o in outcomes {
        let r = &o.report;
        let name = if r.accel.params.is_empty() {
            r.accel.name.clone()
        } else {
            format!("{}:{}", r.accel.name, r.accel.params)
        };
        s.push_str(&format!("{:<width$} {:>9.3} {:>11}", name, r.accel.build_seconds, r.accel.memory_bytes));
        for class in &classes {
            let sel = class.starts_with('E') && class.len() > 2;
            match r.classes.0.iter().find(|(n, _)| n == class) {
                Some((_, c)) => {
                    if sel {
                        s.push_str(&format!(" {:>12}", c.pyramid_faces.unwrap_or(0)));
                    }
                    s.push_str(&format!(" {:>12} {:>8} {:>8.3}", c.faces_tested, tested_per_intersected(c), c.seconds))
                }
                None => s.push_str(&format!(" {:>12} {:>8} {:>8}", "-", "-", "-")),
            }
        }
        s.push('\n');
    }
    s
}

/// The structures whose `events`, `curves` or `faces_intersected` differ from
/// the first run's (which is brute force under `--accel all`); with
/// `--reach visible`, `events` and `curves` only (`faces_intersected` then
/// counts the faces a structure returned within each event's reach).
pub fn disagreements(outcomes: &[Outcome]) -> Vec<String> {
    let Some(first) = outcomes.first() else { return Vec::new() };
    let key = |r: &penumbra_propagate::RunResult| {
        let mut c = penumbra_propagate::invariant_counts(r);
        if r.reach == penumbra_propagate::Reach::Visible {
            c.values_mut().for_each(|v| v.2 = 0);
        }
        c
    };
    let base = key(&first.result);
    outcomes
        .iter()
        .skip(1)
        .filter(|o| key(&o.result) != base)
        .map(|o| format!("{}:{}", o.report.accel.name, o.report.accel.params))
        .collect()
}

/// What `penumbra run` produced.
pub struct RunOutput {
    /// One run per structure.
    pub outcomes: Vec<Outcome>,
    /// The scene.
    pub scene: Scene,
    /// The mesh built for `--mesh` / `--image`, if asked for.
    pub mesh: Option<MeshSummary>,
}

/// The extension of an output file, lower case.
fn extension(p: &Path) -> String {
    p.extension().and_then(|e| e.to_str()).unwrap_or("").to_ascii_lowercase()
}

/// The view of `--image` (and of `--receivers visible`): the manifest's
/// `[camera]`, else the automatic one at 960 × 720.
fn picture_view(scene: &Scene) -> penumbra_mesh::render::View {
    match &scene.camera {
        Some(c) => penumbra_mesh::render::View::from_camera(c),
        None => penumbra_mesh::render::View::auto(scene, 960, 720),
    }
}

/// Builds, lights and writes the mesh and the picture of `--mesh` / `--image`.
fn mesh_outputs(
    args: &RunArgs,
    scene: &Scene,
    accel: &dyn Accelerator,
    result: &RunResult,
    shading: Shading,
) -> Result<MeshSummary, CliError> {
    let opt = penumbra_mesh::MeshOptions {
        arc_tolerance: args.arc_tolerance,
        max_edge: args.max_edge,
        min_angle_deg: args.min_angle,
        ..penumbra_mesh::MeshOptions::default()
    };
    let t0 = Instant::now();
    let mesh = penumbra_mesh::build_mesh(scene, &result.curves, &opt).map_err(CliError::Mesh)?;
    let mesh_seconds = t0.elapsed().as_secs_f64();
    let t1 = Instant::now();
    let lit = match shading {
        Shading::None => None,
        Shading::Exact => Some(penumbra_mesh::shade::light_mesh(scene, accel, &mesh, None).map_err(CliError::Mesh)?),
        Shading::MonteCarlo(n) => {
            Some(penumbra_mesh::shade::light_mesh(scene, accel, &mesh, Some(n)).map_err(CliError::Mesh)?)
        }
    };
    let shading_seconds = if lit.is_some() { t1.elapsed().as_secs_f64() } else { 0.0 };
    if let Some(p) = &args.mesh {
        let bytes = match extension(p).as_str() {
            "obj" => penumbra_mesh::io::obj(&mesh, lit.as_ref()).into_bytes(),
            _ => {
                let f = match args.mesh_format {
                    MeshFormat::Binary => penumbra_mesh::io::PlyFormat::Binary,
                    MeshFormat::Ascii => penumbra_mesh::io::PlyFormat::Ascii,
                };
                penumbra_mesh::io::ply(&mesh, lit.as_ref(), f)
            }
        };
        write_atomic(p, &bytes)?;
    }
    if let Some(p) = &args.image {
        let view = picture_view(scene);
        let img = penumbra_mesh::render::render(&mesh, lit.as_ref(), &view, args.image_curves);
        let mut bytes = Vec::new();
        img.write_to(&mut std::io::Cursor::new(&mut bytes), image::ImageFormat::Png)
            .map_err(|e| CliError::Output(p.clone(), std::io::Error::other(e.to_string())))?;
        write_atomic(p, &bytes)?;
    }
    Ok(MeshSummary {
        vertices: mesh.vertices.len(),
        triangles: mesh.triangles.len(),
        stats: mesh.stats,
        mesh_seconds,
        shading_seconds,
        evaluations: lit.as_ref().map_or(0, |l| l.evaluations),
        candidates: lit.as_ref().map_or(0, |l| l.candidates),
    })
}

/// `--predicates` values (the library's unfiltered floating-point baseline is
/// for tests and benches only).
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum PredicateArg {
    /// Floating-point filters with an exact fallback.
    Fast,
    /// Every decision in exact arithmetic.
    Exact,
}

/// `--reach` values ([`penumbra_propagate::Reach`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum ReachArg {
    /// Every face a wedge meets.
    Whole,
    /// Outwards until the visible part is settled.
    Visible,
}

impl From<ReachArg> for penumbra_propagate::Reach {
    fn from(r: ReachArg) -> Self {
        match r {
            ReachArg::Whole => penumbra_propagate::Reach::Whole,
            ReachArg::Visible => penumbra_propagate::Reach::Visible,
        }
    }
}

/// `--receivers` values.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum ReceiversArg {
    /// Faces whose front faces a light point.
    Facing,
    /// Every face.
    All,
    /// Facing faces the picture's camera may see (the manifest's `[camera]`,
    /// else the automatic view; conservative: frustum and front faces, no
    /// occlusion test).
    Visible,
}

/// `--classes` values.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum ClassArg {
    /// What each light can cast.
    Auto,
    /// All five (narrowed to what each light can cast).
    All,
    /// Light vertex + scene edge.
    Ve,
    /// Light edge + scene vertex.
    Ev,
    /// Light edge + two scene edges.
    Eee,
    /// Scene vertex + scene edge, lines through the light.
    Evn,
    /// Three scene edges, lines through the light.
    Eeen,
}

/// The class request of `--classes`.
fn class_spec(v: &[ClassArg]) -> Result<ClassSpec, CliError> {
    use penumbra_scene::EventClass as E;
    if v.len() > 1 && v.iter().any(|c| matches!(c, ClassArg::Auto | ClassArg::All)) {
        return Err(CliError::Usage("--classes: `auto` and `all` stand alone, not in a list".into()));
    }
    let mut list: Vec<E> = Vec::new();
    for c in v {
        let e = match c {
            ClassArg::Auto => return Ok(ClassSpec::Auto),
            ClassArg::All => return Ok(ClassSpec::List(E::ALL.to_vec())),
            ClassArg::Ve => E::Ve,
            ClassArg::Ev => E::Ev,
            ClassArg::Eee => E::Eee,
            ClassArg::Evn => E::Evn,
            ClassArg::Eeen => E::Eeen,
        };
        if !list.contains(&e) {
            list.push(e);
        }
    }
    list.sort();
    Ok(ClassSpec::List(list))
}

/// Runs `penumbra run` for every structure named by `--accel`.
pub fn run(args: &RunArgs, show_progress: bool) -> Result<RunOutput, CliError> {
    let mode = match args.predicates {
        PredicateArg::Fast => Mode::Fast,
        PredicateArg::Exact => Mode::Exact,
    };
    let shading: Shading = args.shading.parse().map_err(CliError::Usage)?;
    if let Some(p) = &args.mesh
        && !matches!(extension(p).as_str(), "ply" | "obj")
    {
        return Err(CliError::Usage(format!("--mesh: expected a .ply or .obj file, got {}", p.display())));
    }
    if let Some(p) = &args.image
        && extension(p) != "png"
    {
        return Err(CliError::Usage(format!("--image: expected a .png file, got {}", p.display())));
    }
    if !(args.arc_tolerance.is_finite() && args.arc_tolerance > 0.0 && args.arc_tolerance <= 0.1) {
        return Err(CliError::Usage(format!("--arc-tolerance must be in (0, 0.1], got {}", args.arc_tolerance)));
    }
    let mesh_opt = penumbra_mesh::MeshOptions {
        arc_tolerance: args.arc_tolerance,
        max_edge: args.max_edge,
        min_angle_deg: args.min_angle,
        ..penumbra_mesh::MeshOptions::default()
    };
    mesh_opt.check().map_err(|e| CliError::Usage(e.to_string()))?;
    let guard =
        args.max_memory.or_else(memory::default_limit).map(|l| memory::MemoryGuard::start(l, "loading the scene"));
    let phase = |p: String| {
        if let Some(g) = &guard {
            g.set_phase(p);
        }
    };
    let scene = penumbra_scene::load(&args.scene).map_err(CliError::Scene)?;
    let classes: ClassSpec = match &args.classes {
        Some(c) => class_spec(c)?,
        None => scene.classes.clone(),
    };
    let receivers: Receivers = match args.receivers {
        Some(ReceiversArg::Facing) => Receivers::Facing,
        Some(ReceiversArg::All) => Receivers::All,
        Some(ReceiversArg::Visible) => Receivers::Visible,
        None => scene.receivers,
    };
    if args.threads == Some(0) {
        return Err(CliError::Usage("--threads must be at least 1".into()));
    }
    if !(args.eee_tolerance.is_finite() && args.eee_tolerance > 0.0 && args.eee_tolerance <= 0.5) {
        return Err(CliError::Usage(format!(
            "--eee-tolerance must be a number in (0, 0.5], got {}",
            args.eee_tolerance
        )));
    }
    let specs = penumbra::structures::expand(&args.accel);
    // The faces the picture's camera may see, for `--receivers visible`.
    let visible_faces = (receivers == Receivers::Visible)
        .then(|| std::sync::Arc::new(penumbra_mesh::render::visible_faces(&scene, &picture_view(&scene))));
    let cfg = Config {
        classes,
        mode,
        receivers,
        threads: args.threads,
        eee_tolerance: args.eee_tolerance,
        visible_faces,
        record_faces: false,
        reach: args.reach.into(),
    };
    let bar = progress_bar(show_progress);
    let mut outcomes = Vec::new();
    let mut mesh = None;
    let want_mesh = args.mesh.is_some() || args.image.is_some();
    for spec in &specs {
        phase(format!("the build of {spec}"));
        let (accel, build_seconds) = build_accel(spec, &scene)?;
        bar.set_prefix(spec.clone());
        let to_bar = progress_to(&bar);
        let on_progress = |p: Progress| {
            match p {
                Progress::Enumerate(c) => phase(format!("{} enumeration ({spec})", c.name())),
                Progress::Start(c, n) => phase(format!("{} propagation of {n} events ({spec})", c.name())),
                _ => {}
            }
            to_bar(p);
        };
        let result = penumbra_propagate::run(&scene, accel.as_ref(), &cfg, Some(&on_progress))
            .map_err(|e| CliError::Run(e.to_string()))?;
        let report = Report::new(&scene, accel.as_ref(), build_seconds, mode, receivers, &result);
        if want_mesh && mesh.is_none() {
            bar.set_message("mesh");
            phase("the mesh".into());
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(result.threads)
                .build()
                .map_err(|e| CliError::Run(e.to_string()))?;
            mesh = Some(pool.install(|| mesh_outputs(args, &scene, accel.as_ref(), &result, shading))?);
        }
        outcomes.push(Outcome { report, result });
    }
    bar.finish_and_clear();
    phase("writing the output".into());
    if let Some(p) = &args.json {
        let text = if outcomes.len() == 1 {
            outcomes[0].report.to_json()
        } else {
            serde_json::to_string_pretty(&outcomes.iter().map(|o| &o.report).collect::<Vec<_>>())
                .expect("reports serialise")
        };
        write_atomic(p, text.as_bytes())?;
    }
    if let Some(p) = &args.curves {
        let curves = &outcomes[0].result.curves;
        let json = p.extension().is_some_and(|e| e.eq_ignore_ascii_case("json"));
        let text = if json { curves_json(&scene, curves) } else { curves_obj(&scene, curves, args.arc_tolerance) };
        write_atomic(p, text.as_bytes())?;
    }
    Ok(RunOutput { outcomes, scene, mesh })
}
