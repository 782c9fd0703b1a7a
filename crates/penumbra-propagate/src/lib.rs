//! # penumbra-propagate
//!
//! The driver: for each event of the requested classes, build its exact
//! surface, query the [`Accelerator`] for candidate faces, run the exact
//! surface-vs-triangle test on each candidate, solve visibility inside the
//! surface, and emit the discontinuity curves and the statistics of DESIGN §9.
//!
//! Events are processed in parallel with rayon; results are collected in
//! event order, so curves and every count are identical for any thread count.
//!
//! Depends on geom, scene, events and accel; must not depend on any concrete
//! acceleration structure other than the trait (the caller picks one).

pub mod eee;
mod reach;
pub mod report;

pub use reach::Reach;
pub use report::{AccelInfo, ClassStats, Report, SceneInfo};

use glam::DVec3;
use penumbra_accel::{Accelerator, BruteForce, QueryStats, Scratch, WedgeQuery};
use penumbra_events::{EventClass, PlanarEvent, SkipReason, enumerate_ev, enumerate_evn, enumerate_ve};
use penumbra_geom::visibility::{Piece, all_occluded, occluders_may_cover, solve};
use penumbra_geom::{Lin, Mode, PendingFar, PlanarWedge, Predicates, PreparedPlane, RationalArc, Sign};
use penumbra_scene::{ClassSpec, LightKind, Receivers, Scene};
use rayon::prelude::*;
use std::collections::BTreeMap;
use std::time::Instant;

/// Why a run could not start.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum PropagateError {
    /// The thread pool could not be built.
    #[error("cannot start {threads} worker threads: {message}")]
    Threads {
        /// Requested count.
        threads: usize,
        /// The error.
        message: String,
    },
    /// `threads = 0`.
    #[error("--threads must be at least 1")]
    ZeroThreads,
    /// [`exact_candidates`] of a class without planar wedges.
    #[error("{0:?} events are not planar wedges: exact candidates are for VE, EV and EVn")]
    NotPlanar(EventClass),
    /// [`exact_volume_candidates`] without the faces each event met: the
    /// statistics are not from a run of this class over this scene with
    /// [`Config::record_faces`].
    #[error("{0:?}: the faces met by each event were not recorded (run the class over this scene with record_faces)")]
    FacesNotRecorded(EventClass),
    /// The structure was built over a different triangle list.
    #[error("the acceleration structure holds {accel} faces, the scene {scene}: build it over the scene's triangles")]
    AccelFaces {
        /// Faces in the structure.
        accel: usize,
        /// Faces in the scene.
        scene: usize,
    },
    /// The structure's invariants fail over the scene's triangles
    /// ([`Accelerator::validate`]).
    #[error("the acceleration structure is not valid for this scene: {0}")]
    InvalidStructure(#[from] penumbra_accel::InvalidStructure),
    /// A `Config::eee_tolerance` outside (0, 0.5].
    #[error("eee_tolerance must be a number in (0, 0.5], got {0}")]
    EeeTolerance(f64),
    /// `Receivers::Visible` without `Config::visible_faces` for every face.
    #[error("receivers `visible` need the faces the camera may see, one flag per scene face")]
    NoVisibleFaces,
}

/// Events propagated at once (in parallel) before their results are folded
/// into the statistics and curves.
const PROPAGATE_CHUNK: usize = 1 << 14;

/// Propagates `events` in parallel, [`PROPAGATE_CHUNK`] at a time (`one`,
/// with a worker's buffers from `buffers`, gets each event and its index),
/// and hands each result to `fold` in event order before the next chunk
/// starts, so that only one chunk's results are held at once; then hands
/// each event of the chunk to `release`, which may free what the event
/// holds (the run needs it no more, and its memory goes to the results that
/// follow). Ticks `progress` once per event.
pub(crate) fn propagate_chunked<E: Sync, B, R: Send>(
    events: &mut [E],
    progress: Option<&(dyn Fn(Progress) + Sync)>,
    buffers: impl Fn() -> B + Sync,
    one: impl Fn(&E, u32, &mut B) -> R + Sync,
    mut fold: impl FnMut(u32, R),
    release: impl Fn(&mut E),
) {
    for (c, chunk) in events.chunks_mut(PROPAGATE_CHUNK).enumerate() {
        let base = c * PROPAGATE_CHUNK;
        let results: Vec<R> = chunk
            .par_iter()
            .enumerate()
            .map_init(&buffers, |buf, (k, ev)| {
                let r = one(ev, (base + k) as u32, buf);
                if let Some(p) = progress {
                    p(Progress::Tick);
                }
                r
            })
            .collect();
        for (k, r) in results.into_iter().enumerate() {
            fold((base + k) as u32, r);
        }
        chunk.iter_mut().for_each(&release);
    }
}

/// What to compute.
#[derive(Clone, Debug)]
pub struct Config {
    /// Classes to compute (`Auto`: what the light and scene call for, DESIGN §7).
    pub classes: ClassSpec,
    /// Predicate mode.
    pub mode: Mode,
    /// Which faces receive curves.
    pub receivers: Receivers,
    /// Worker threads (`None`: rayon's default, one per core).
    pub threads: Option<usize>,
    /// Parameter tolerance of the EEE and EEEn visibility refinement: every
    /// parameter where the visible face changes is located to within it
    /// (`--eee-tolerance`).
    pub eee_tolerance: f64,
    /// With `Receivers::Visible`: per face, whether the camera may see it
    /// (required then; faces it cannot see receive no curves, counted as
    /// `receiver_faces_away`).
    pub visible_faces: Option<std::sync::Arc<Vec<bool>>>,
    /// Record, per EEE / EEEn event, the faces its surface meets
    /// ([`ClassStats::faces_met`]); off, a run keeps only their count.
    pub record_faces: bool,
    /// How far planar wedges are explored (`--reach`).
    pub reach: Reach,
}

impl Config {
    /// Checks the values `run` needs: at least one thread, an EEE tolerance
    /// in (0, 0.5] (a NaN would silently give no EEE curves), and the visible
    /// faces that `Receivers::Visible` needs.
    pub fn validate(&self) -> Result<(), PropagateError> {
        if self.threads == Some(0) {
            return Err(PropagateError::ZeroThreads);
        }
        let t = self.eee_tolerance;
        if !(t.is_finite() && t > 0.0 && t <= 0.5) {
            return Err(PropagateError::EeeTolerance(t));
        }
        if self.receivers == Receivers::Visible && self.visible_faces.is_none() {
            return Err(PropagateError::NoVisibleFaces);
        }
        Ok(())
    }
}

/// The default EEE refinement tolerance (in the light-edge parameter `t ∈ [0, 1]`).
pub const DEFAULT_EEE_TOLERANCE: f64 = 1e-9;

impl Default for Config {
    fn default() -> Self {
        Config {
            classes: ClassSpec::Auto,
            mode: Mode::Fast,
            receivers: Receivers::Facing,
            threads: None,
            eee_tolerance: DEFAULT_EEE_TOLERANCE,
            visible_faces: None,
            record_faces: false,
            reach: Reach::Whole,
        }
    }
}

/// The features that generate an event (light vertices and edges index the
/// light's vertex list; scene edges index `scene.adjacency.edges`, scene
/// vertices `scene.vertices`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
#[non_exhaustive]
pub enum Generators {
    /// A light vertex and a scene edge.
    Ve {
        /// Light vertex.
        light_vertex: u32,
        /// Scene edge.
        edge: u32,
    },
    /// A light edge and a scene vertex.
    Ev {
        /// Light edge (from light vertex `i` to `i + 1`).
        light_edge: u32,
        /// Scene vertex.
        vertex: u32,
    },
    /// A scene vertex and a scene edge (non-emitter).
    Evn {
        /// Scene vertex.
        vertex: u32,
        /// Scene edge.
        edge: u32,
    },
    /// A light edge and two scene edges.
    Eee {
        /// Light edge.
        light_edge: u32,
        /// Scene edges.
        edges: [u32; 2],
    },
    /// Three scene edges (non-emitter).
    Eeen {
        /// Scene edges, the parameter edge first.
        edges: [u32; 3],
    },
}

impl Generators {
    /// The generators of a planar event.
    pub fn of_planar(ev: &PlanarEvent) -> Generators {
        match *ev {
            PlanarEvent::Ve(e) => Generators::Ve { light_vertex: e.light_vertex, edge: e.edge },
            PlanarEvent::Ev(e) => Generators::Ev { light_edge: e.light_edge, vertex: e.vertex },
            PlanarEvent::Evn(e) => Generators::Evn { vertex: e.vertex, edge: e.edge },
        }
    }
}

/// One discontinuity curve on one face.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Curve {
    /// The event class that cast it.
    pub class: EventClass,
    /// Index of the event within its class (enumeration order).
    pub event: u32,
    /// The features that generate the event.
    pub generators: Generators,
    /// The receiving face.
    pub face: u32,
    /// The light that casts it (an index into `Scene::lights`).
    pub light: u32,
    /// Generator parameters of its end critical lines.
    pub u: [f64; 2],
    /// Endpoints.
    pub points: [DVec3; 2],
    /// The exact form of a conic curve (EEE): the hit point of the critical
    /// line at parameter `t ∈ u` on the face plane; `None` for segments.
    pub arc: Option<RationalArc>,
}

/// A curve as JSON: `class` (`"VE"` …), `light`, `event`, `generators` (one key
/// naming the class, e.g. `{"ve": {"light_vertex": 0, "edge": 7}}`), `face`,
/// `u`, `points` (two `[x, y, z]`), and `arc` (`{"num": [three [x, y, z]],
/// "den": [three numbers]}`) or `null`.
impl serde::Serialize for Curve {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        use serde::ser::SerializeStruct;
        #[derive(serde::Serialize)]
        struct Arc {
            num: [[f64; 3]; 3],
            den: [f64; 3],
        }
        let mut st = s.serialize_struct("Curve", 8)?;
        st.serialize_field("class", self.class.name())?;
        st.serialize_field("light", &self.light)?;
        st.serialize_field("event", &self.event)?;
        st.serialize_field("generators", &self.generators)?;
        st.serialize_field("face", &self.face)?;
        st.serialize_field("u", &self.u)?;
        st.serialize_field("points", &self.points.map(|p| p.to_array()))?;
        st.serialize_field("arc", &self.arc.map(|a| Arc { num: a.num.map(|p| p.to_array()), den: a.den }))?;
        st.end()
    }
}

/// Progress notifications for long runs.
#[derive(Clone, Copy, Debug)]
#[non_exhaustive]
pub enum Progress {
    /// A class's enumeration starts.
    Enumerate(EventClass),
    /// A class's propagation starts with this many events.
    Start(EventClass, u64),
    /// One more event of the current class is done.
    Tick,
}

/// The result of a run: statistics per class and the curves.
#[derive(Clone, Debug)]
pub struct RunResult {
    /// Per class, in report order: summed over the lights.
    pub classes: Vec<(EventClass, ClassStats)>,
    /// All curves, in light order, then class order, then event order, then
    /// parameter order.
    pub curves: Vec<Curve>,
    /// Per light of `Scene::lights`: its own statistics.
    pub lights: Vec<LightRun>,
    /// Fast-mode filter fallbacks during the run (0 in exact mode).
    pub fallbacks: u64,
    /// Worker threads used.
    pub threads: usize,
    /// How far planar wedges were explored.
    pub reach: Reach,
}

impl RunResult {
    /// The statistics of `class` (summed over the lights), if it was computed.
    pub fn class(&self, class: EventClass) -> Option<&ClassStats> {
        self.classes.iter().find(|(c, _)| *c == class).map(|(_, s)| s)
    }
}

/// One light's part of a run.
#[derive(Clone, Debug, PartialEq)]
pub struct LightRun {
    /// Per class, in report order (all zero when skipped).
    pub classes: Vec<(EventClass, ClassStats)>,
    /// Why the light casts nothing, when it was not propagated at all:
    /// `scene_behind_light` (no scene vertex strictly in front of its plane)
    /// or `no_receiver_faces_it` (with `facing` receivers, every face faces
    /// away from it).
    pub skipped: Option<&'static str>,
    /// Its curves (a range of `RunResult::curves`).
    pub curves: std::ops::Range<usize>,
}

/// Why light-scene `scene` (one light) casts nothing, if it does not;
/// `facing_away` is its [`faces_facing_away`].
pub fn light_skip_reason(
    scene: &Scene,
    receivers: Receivers,
    facing_away: &[bool],
    pred: &Predicates,
) -> Option<&'static str> {
    if scene.light.kind() != LightKind::Polygon {
        return None;
    }
    if !scene.vertices.iter().any(|&v| scene.light.in_front(v, pred)) {
        return Some("scene_behind_light");
    }
    if receivers != Receivers::All && facing_away.iter().all(|&a| a) {
        return Some("no_receiver_faces_it");
    }
    None
}

impl ClassStats {
    /// Adds `o`'s counts and time to these (the sum over lights).
    pub fn add(&mut self, o: &ClassStats) {
        self.events += o.events;
        self.curves += o.curves;
        self.faces_intersected += o.faces_intersected;
        self.faces_tested += o.faces_tested;
        self.pyramid_faces = match (self.pyramid_faces, o.pyramid_faces) {
            (None, None) => None,
            (a, b) => Some(a.unwrap_or(0) + b.unwrap_or(0)),
        };
        self.degenerate += o.degenerate;
        self.refinement_steps += o.refinement_steps;
        self.faces_met.extend_from_slice(&o.faces_met);
        self.seconds += o.seconds;
        for (k, v) in &o.skipped {
            *self.skipped.entry(*k).or_default() += v;
        }
    }
}

/// The classes a run computes: the request narrowed to what the light can
/// cast (a point light has only VE; DESIGN §7).
pub fn resolve_classes(scene: &Scene, spec: &ClassSpec) -> Result<Vec<EventClass>, PropagateError> {
    let castable: &[EventClass] = match scene.light.kind() {
        LightKind::Point => &[EventClass::Ve],
        LightKind::Segment => &[EventClass::Ve, EventClass::Ev, EventClass::Eee],
        LightKind::Polygon => &EventClass::ALL,
    };
    let want: Vec<EventClass> = match spec {
        ClassSpec::Auto => castable.to_vec(),
        ClassSpec::List(v) => v.iter().copied().filter(|c| castable.contains(c)).collect(),
    };
    Ok(want)
}

struct EventOut {
    tested: u64,
    intersected: u64,
    faces_away: u64,
    adjacent: u64,
    curves: Vec<Curve>,
}

/// Runs the propagation of `scene` through `accel`, which must have been built
/// over `scene.triangle(0..)` in order: every light of `scene.lights` in
/// turn (each as [`Scene::for_light`] sees it), a light that casts nothing
/// skipped with its reason ([`light_skip_reason`]). Curves carry their
/// light; the classes are summed over the lights, and each light's are in
/// `lights`.
pub fn run(
    scene: &Scene,
    accel: &dyn Accelerator,
    cfg: &Config,
    progress: Option<&(dyn Fn(Progress) + Sync)>,
) -> Result<RunResult, PropagateError> {
    cfg.validate()?;
    if accel.faces() != scene.triangles.len() {
        return Err(PropagateError::AccelFaces { accel: accel.faces(), scene: scene.triangles.len() });
    }
    accel.validate(&scene.triangle_positions())?;
    let pred = Predicates::new(cfg.mode);
    let mut total: Option<RunResult> = None;
    let mut lights = Vec::with_capacity(scene.lights.len());
    for k in 0..scene.lights.len().max(1) {
        let own;
        let one = if scene.lights.len() > 1 {
            own = scene.for_light(k);
            &own
        } else {
            scene
        };
        // The light's own predicates (its run reports their fallbacks), and
        // its faces turned away, computed once for the skip and the run.
        let light_pred = Predicates::new(cfg.mode);
        let facing_away = faces_facing_away(one, &light_pred);
        let skipped = light_skip_reason(one, cfg.receivers, &facing_away, &pred);
        let mut r = match skipped {
            None => run_light(one, accel, cfg, &light_pred, facing_away, progress)?,
            Some(_) => {
                let classes = resolve_classes(one, &cfg.classes)?;
                let threads = cfg.threads.unwrap_or_else(rayon::current_num_threads);
                RunResult {
                    classes: classes.into_iter().map(|c| (c, ClassStats::default())).collect(),
                    curves: Vec::new(),
                    lights: Vec::new(),
                    fallbacks: 0,
                    threads,
                    reach: cfg.reach,
                }
            }
        };
        for c in &mut r.curves {
            c.light = k as u32;
        }
        let start = total.as_ref().map_or(0, |t| t.curves.len());
        lights.push(LightRun { classes: r.classes.clone(), skipped, curves: start..start + r.curves.len() });
        match &mut total {
            None => total = Some(r),
            Some(t) => {
                for (class, st) in r.classes {
                    match t.classes.iter_mut().find(|(c, _)| *c == class) {
                        Some((_, s)) => s.add(&st),
                        None => t.classes.push((class, st)),
                    }
                }
                t.classes.sort_by_key(|(c, _)| *c);
                t.curves.extend(r.curves);
                t.fallbacks += r.fallbacks;
            }
        }
    }
    let mut total = total.expect("a scene has a light");
    total.lights = lights;
    Ok(total)
}

/// [`run`] for a scene of one light, through `pred`, with its
/// [`faces_facing_away`].
fn run_light(
    scene: &Scene,
    accel: &dyn Accelerator,
    cfg: &Config,
    pred: &Predicates,
    facing_away: Vec<bool>,
    progress: Option<&(dyn Fn(Progress) + Sync)>,
) -> Result<RunResult, PropagateError> {
    let classes = resolve_classes(scene, &cfg.classes)?;
    let threads = match cfg.threads {
        Some(0) => return Err(PropagateError::ZeroThreads),
        Some(n) => n,
        None => rayon::current_num_threads(),
    };
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .map_err(|e| PropagateError::Threads { threads, message: e.to_string() })?;
    let faces_away = receiving_faces_away(facing_away, cfg)?;
    let planes: Vec<Lin> = (0..scene.triangles.len() as u32)
        .map(|f| {
            let [a, b, c] = scene.triangle(f);
            Lin::plane(a, b, c)
        })
        .collect();
    let ctx =
        PlanarRun { scene, accel, pred, planes: &planes, faces_away: &faces_away, cfg, scale: reach::Scale::of(scene) };
    let mut out_classes = Vec::new();
    let mut curves = Vec::new();
    pool.install(|| {
        for class in classes {
            let t0 = Instant::now();
            if let Some(p) = progress {
                p(Progress::Enumerate(class));
            }
            if class == EventClass::Eee || class == EventClass::Eeen {
                let run = if class == EventClass::Eee { eee::run_eee } else { eee::run_eeen };
                let (mut st, c) = run(scene, accel, pred, &faces_away, cfg, progress, eee::Culling::Tight);
                st.seconds = t0.elapsed().as_secs_f64();
                if curves.is_empty() {
                    curves = c;
                } else {
                    curves.extend(c);
                }
                out_classes.push((class, st));
                continue;
            }
            let mut en = match class {
                EventClass::Ve => enumerate_ve(scene, pred),
                EventClass::Ev => enumerate_ev(scene, pred),
                EventClass::Evn => enumerate_evn(scene, accel, pred),
                _ => unreachable!("resolve_classes only returns implemented classes"),
            };
            if let Some(p) = progress {
                p(Progress::Start(class, en.events.len() as u64));
            }
            let mut st = ClassStats { events: en.events.len() as u64, ..ClassStats::default() };
            if class == EventClass::Evn {
                st.pyramid_faces = Some(en.pyramid_faces);
            }
            st.skipped.extend(en.skipped.iter().map(|(k, v)| (*k, *v)));
            let (mut away, mut adjacent) = (0, 0);
            propagate_chunked(
                &mut en.events,
                progress,
                PlanarBuffers::default,
                |ev, ei, buf| propagate_one(&ctx, class, ei, ev, buf),
                |_, r: EventOut| {
                    st.faces_tested += r.tested;
                    st.faces_intersected += r.intersected;
                    st.curves += r.curves.len() as u64;
                    away += r.faces_away;
                    adjacent += r.adjacent;
                    curves.extend(r.curves);
                },
                // (A planar event holds nothing on the heap.)
                |_| {},
            );
            st.skipped.insert(SkipReason::AdjacentToFeature, adjacent);
            if cfg.receivers != Receivers::All {
                st.skipped.insert(SkipReason::ReceiverFacesAway, away);
            }
            st.seconds = t0.elapsed().as_secs_f64();
            out_classes.push((class, st));
        }
    });
    Ok(RunResult {
        classes: out_classes,
        curves,
        lights: Vec::new(),
        fallbacks: pred.fallbacks(),
        threads,
        reach: cfg.reach,
    })
}

/// Per face: whether it receives no curves under `cfg.receivers` (other than
/// `all`): its front faces away from every light point (`away`, from
/// [`faces_facing_away`]), or, for `visible`, the camera cannot see it.
fn receiving_faces_away(mut away: Vec<bool>, cfg: &Config) -> Result<Vec<bool>, PropagateError> {
    if cfg.receivers == Receivers::Visible {
        let seen = cfg.visible_faces.as_ref().ok_or(PropagateError::NoVisibleFaces)?;
        if seen.len() != away.len() {
            return Err(PropagateError::NoVisibleFaces);
        }
        for (a, s) in away.iter_mut().zip(seen.iter()) {
            *a |= !s;
        }
    }
    Ok(away)
}

/// Per face: whether its front faces away from every light point (every light
/// vertex strictly behind or on its plane).
pub fn faces_facing_away(scene: &Scene, pred: &Predicates) -> Vec<bool> {
    (0..scene.triangles.len() as u32)
        .map(|f| {
            let [a, b, c] = scene.triangle(f);
            scene.light.vertices().iter().all(|l| pred.orient3d(a, b, c, *l) != Sign::Positive)
        })
        .collect()
}

/// What every planar event of a class is propagated against: the scene and
/// its structure, the predicates, each face's plane and whether it receives.
struct PlanarRun<'a> {
    scene: &'a Scene,
    accel: &'a dyn Accelerator,
    pred: &'a Predicates,
    planes: &'a [Lin],
    faces_away: &'a [bool],
    cfg: &'a Config,
    /// The scale of the scene's shells ([`Reach::Visible`]).
    scale: reach::Scale,
}

/// One worker's buffers for planar events, reused from event to event.
#[derive(Default)]
struct PlanarBuffers {
    scratch: Scratch,
    cands: Vec<u32>,
    /// With [`Reach::Visible`]: the faces the event's queries returned so
    /// far, ascending.
    seen: Vec<u32>,
    /// The traces cut so far: near and back, then far ones from
    /// [`Cast::cut_far`] (sorted for the sweep by [`Cast::sweep`]).
    pieces: Vec<Piece>,
    /// Faces with a far trace whose points are not cut yet.
    pending: Vec<(u32, PendingFar)>,
}

/// One planar event: its wedge's candidates, their exact cuts, the
/// visibility sweep, and the curves on the faces that receive. With
/// [`Reach::Visible`], the wedge is explored in shells outwards from its
/// feature ([`reach::cast_in_reaches`]); otherwise at once.
fn propagate_one(
    run: &PlanarRun,
    class: EventClass,
    event_index: u32,
    ev: &PlanarEvent,
    buf: &mut PlanarBuffers,
) -> EventOut {
    let mut out = EventOut { tested: 0, intersected: 0, faces_away: 0, adjacent: 0, curves: Vec::new() };
    let (wedge, mut q) = event_wedge(run.scene, ev, run.pred);
    let reach = match run.cfg.reach {
        Reach::Visible => reach::WedgeReach::new(&wedge, &q, &run.scale),
        Reach::Whole => None,
    };
    let mut cast = Cast { run, ev, wedge: &wedge, buf, out: &mut out };
    let vis = match reach {
        None => cast.whole(&q),
        Some(reach) => reach::cast_in_reaches(&mut cast, &mut q, &reach),
    };
    let Outcome::Solved(vis) = vis else { return out };
    for s in vis.spans {
        if run.cfg.receivers != Receivers::All && run.faces_away[s.face as usize] {
            out.faces_away += 1;
            continue;
        }
        out.curves.push(Curve {
            class,
            event: event_index,
            generators: Generators::of_planar(ev),
            face: s.face,
            light: 0,
            u: s.u,
            points: s.points,
            arc: None,
        });
    }
    out
}

/// What casting a planar wedge through the faces found so far gave.
enum Outcome {
    /// The near traces cover every critical line: no curves.
    Occluded,
    /// No far trace (casting the whole wedge at once: no curves).
    NoFar,
    /// The visibility sweep over the traces found so far.
    Solved(penumbra_geom::visibility::Visibility),
}

/// One planar event's cast, query by query: the traces of the faces found
/// so far accumulate in the buffers, each face cut once.
struct Cast<'r, 'a> {
    run: &'r PlanarRun<'a>,
    ev: &'r PlanarEvent,
    wedge: &'r PlanarWedge,
    buf: &'r mut PlanarBuffers,
    out: &'r mut EventOut,
}

impl Cast<'_, '_> {
    /// The whole wedge's cast through `q`: its faces, the occlusion of
    /// their near traces, and the visibility sweep when some far trace may
    /// receive.
    fn whole(&mut self, q: &WedgeQuery) -> Outcome {
        let PlanarRun { pred, .. } = *self.run;
        self.add(q, true);
        let PlanarBuffers { pieces, pending, .. } = &*self.buf;
        // Curves come from far traces only.
        if pending.is_empty() {
            return Outcome::NoFar;
        }
        // (A floating-point screen first: where the occluders visibly leave a
        // gap, their exact solve alone would not end the event.)
        if !pieces.is_empty() && occluders_may_cover(self.wedge, pieces) && all_occluded(self.wedge, pieces, pred) {
            return Outcome::Occluded;
        }
        self.cut_far();
        Outcome::Solved(self.sweep())
    }

    /// Adds the faces `q` returns that no earlier query of the event did
    /// (`first`: the event's first query, which holds its feature and so
    /// the faces adjacent to it), cut exactly (counted in `out`): their near
    /// and back traces to `pieces`, and the faces with a far trace to
    /// `pending` (for [`Cast::cut_far`]). Returns whether it found a near
    /// trace, and whether a far one.
    fn add(&mut self, q: &WedgeQuery, first: bool) -> (bool, bool) {
        let PlanarRun { scene, accel, pred, planes, cfg, .. } = *self.run;
        let (wedge, out) = (self.wedge, &mut *self.out);
        let PlanarBuffers { scratch, cands, seen, pieces, pending } = &mut *self.buf;
        if first {
            pieces.clear();
            pending.clear();
            seen.clear();
        }
        let before = (pieces.len(), pending.len());
        cands.clear();
        let mut qs = QueryStats::default();
        accel.query_wedge(q, scratch, cands, &mut qs);
        cands.sort_unstable();
        cands.dedup();
        if cfg.reach == Reach::Visible {
            // Only the faces no earlier query of the event returned; `seen`
            // stays ascending.
            if !first {
                cands.retain(|f| seen.binary_search(f).is_err());
            }
            seen.extend_from_slice(cands);
            seen.sort_unstable();
        }
        // Faces adjacent to the generating feature that adjacency and
        // tangency prove inert: they meet the wedge plane only in the feature
        // itself.
        let inert = if first { inert_faces(scene, self.ev, wedge, pred) } else { Vec::new() };
        // The intersection test, the occluders and the far clips first; the
        // far traces' points only when some are non-empty (and, for the whole
        // wedge, the occluders leave a critical line free: on the interior,
        // 41 % of VE events are wholly occluded).
        // (Both ascending: the inert faces are passed in step with the candidates.)
        let mut inert = inert.iter().copied().peekable();
        for &f in cands.iter() {
            while inert.next_if(|&i| i < f).is_some() {}
            if inert.next_if_eq(&f).is_some() {
                out.adjacent += 1;
                continue;
            }
            out.tested += 1;
            let cut = wedge.cut_triangle_near(scene.triangle(f), pred);
            if cut.intersects {
                out.intersected += 1;
            }
            if let Some(ends) = cut.near {
                pieces.push(Piece { face: f, plane: planes[f as usize], near: true, back: false, ends });
            }
            if let Some(ends) = cut.back {
                pieces.push(Piece { face: f, plane: planes[f as usize], near: true, back: true, ends });
            }
            if let Some(far) = cut.far_pending {
                pending.push((f, far));
            }
        }
        (pieces.len() > before.0, pending.len() > before.1)
    }

    /// Cuts the far traces of the faces found since the last call.
    fn cut_far(&mut self) {
        let PlanarRun { scene, pred, planes, .. } = *self.run;
        let PlanarBuffers { pending, pieces, .. } = &mut *self.buf;
        for (f, pf) in pending.drain(..) {
            let ends = self.wedge.cut_triangle_far(scene.triangle(f), &pf, pred);
            pieces.push(Piece { face: f, plane: planes[f as usize], near: false, back: false, ends });
        }
    }

    /// Whether the near traces found so far cover every line, and if not,
    /// the ranges they cover (before any [`Cast::cut_far`]: the pieces are
    /// then near traces only).
    fn near_occlusion(&self) -> (bool, Vec<[f64; 2]>) {
        let PlanarBuffers { pieces, .. } = &*self.buf;
        if pieces.is_empty() {
            return (false, Vec::new());
        }
        penumbra_geom::visibility::occlusion(self.wedge, pieces, self.run.pred)
    }

    /// The visibility sweep over every trace found so far.
    fn sweep(&mut self) -> penumbra_geom::visibility::Visibility {
        let pieces = &mut self.buf.pieces;
        // Pieces in the order of one pass over the candidates: by face, then
        // near, back, far.
        pieces.sort_by_key(|p| (p.face, if !p.near { 2 } else { u8::from(p.back) }));
        solve(self.wedge, pieces, self.run.pred)
    }
}

/// An enumerated planar event's exact wedge and the query the driver sends
/// the structure for it.
fn event_wedge(scene: &Scene, ev: &PlanarEvent, pred: &Predicates) -> (PlanarWedge, WedgeQuery) {
    let wedge = match ev.wedge(scene, pred) {
        Ok(w) => w,
        Err(e) => unreachable!("enumerated events have valid wedges: {e:?}"),
    };
    let Some((plane, regions)) = wedge.bounding_regions() else { unreachable!("a cast wedge has a plane") };
    (wedge, WedgeQuery { plane, regions })
}

/// One planar event's query and the faces its exact test needs
/// ([`exact_candidates`]).
#[derive(Clone, Debug)]
pub struct ExactCandidates {
    /// The query [`run`] sends the structure for the event.
    pub query: WedgeQuery,
    /// The faces whose exact cut with the event's wedge is not empty: they
    /// intersect the surface or give a near, back or far trace (an occluder
    /// or a receiver), and that may touch the query's regions. Ascending;
    /// without the faces adjacent to the feature that [`inert_faces`] rules
    /// out.
    pub faces: Vec<u32>,
}

/// For every event of a planar class (VE, EV, EVn), in enumeration order, the
/// faces a perfect structure would return: those [`run`]'s exact test does
/// not discard (see [`ExactCandidates::faces`]), found by testing every face,
/// among those that may touch the query's regions (the floating-point test of
/// a refined structure: what the query asks for; a cut outside it, such as an
/// EVn wedge's trace between the light and its nearer feature, is not the
/// query's business and changes no result).
/// A structure returning fewer for some query would change the result; one
/// returning exactly these costs nothing beyond the exact test and the
/// visibility sweep, which bounds what any structure can gain over brute
/// force (`cargo xtask compare` runs the driver through them). Runs on
/// rayon's current pool.
pub fn exact_candidates(
    scene: &Scene,
    class: EventClass,
    pred: &Predicates,
) -> Result<Vec<ExactCandidates>, PropagateError> {
    let en = match class {
        EventClass::Ve => enumerate_ve(scene, pred),
        EventClass::Ev => enumerate_ev(scene, pred),
        EventClass::Evn => {
            let tris = scene.triangle_positions();
            enumerate_evn(scene, &BruteForce::build(&tris), pred)
        }
        EventClass::Eee | EventClass::Eeen => return Err(PropagateError::NotPlanar(class)),
    };
    let tris = scene.triangle_positions();
    let eps = penumbra_accel::util::margin(&penumbra_accel::util::Aabb::of_triangles(&tris));
    Ok(en
        .events
        .par_iter()
        .map(|ev| {
            let (wedge, query) = event_wedge(scene, ev, pred);
            let inert = inert_faces(scene, ev, &wedge, pred);
            let faces = (0..scene.triangles.len() as u32)
                .filter(|f| inert.binary_search(f).is_err())
                .filter(|&f| penumbra_accel::util::triangle_may_touch_wedge(&tris[f as usize], &query, eps))
                .filter(|&f| {
                    let cut = wedge.cut_triangle_near(scene.triangle(f), pred);
                    cut.intersects || cut.near.is_some() || cut.back.is_some() || cut.far_pending.is_some()
                })
                .collect();
            ExactCandidates { query, faces }
        })
        .collect())
}

/// For the classes that query volumes (EEE, EVn, EEEn), every volume query
/// [`run`] sends a structure with the faces a perfect structure would
/// return for it: the selection's queries with one face of each edge an
/// event needs ([`penumbra_events::selection_candidates`]), and for EEE and
/// EEEn each event's shaft with the faces its surface meets (`met`: the
/// class's statistics from a run over this scene with
/// [`Config::record_faces`], through any structure — they all agree), and
/// each occluder volume with the faces the driver's occluder filter keeps
/// that a refined structure's clip keeps too (which of them block a line
/// only the visibility search finds). With [`exact_candidates`] (EVn's
/// wedges) this is the whole answer of a structure whose culling is
/// perfect; `cargo xtask compare`
/// runs the driver through it. Empty for VE and EV.
pub fn exact_volume_candidates(
    scene: &Scene,
    class: EventClass,
    pred: &Predicates,
    met: &ClassStats,
) -> Result<Vec<penumbra_events::SelectionCandidates>, PropagateError> {
    eee::volume_candidates(scene, class, pred, met)
}

/// The faces adjacent to an event's generating scene feature whose only
/// contact with the wedge plane is that feature (exact, from adjacency):
/// * an edge `e` (VE, EVn): faces on `e` whose wing lies strictly off the
///   plane — their trace is `e` itself, which the surface excludes;
/// * a vertex `v` (EV and EVn: the vertex; VE and EVn: the edge's two
///   endpoints): faces at `v` whose other two vertices lie strictly on one
///   side of the plane — their trace is the point `v`.
///
/// The surface excludes its generating features (DESIGN §9: a face that only
/// touches a generating edge or vertex is not counted), and a trace of a
/// point or of the feature itself occludes nothing, so the exact test need
/// not run on them; they are counted as `adjacent_to_feature`. Ascending.
pub fn inert_faces(scene: &Scene, ev: &PlanarEvent, wedge: &PlanarWedge, pred: &Predicates) -> Vec<u32> {
    let [w0, w1, w2] = wedge.plane_points;
    let w = PreparedPlane::new(w0, w1, w2);
    let side = |i: u32| pred.orient3d_prepared(&w, scene.vertices[i as usize]);
    let mut v: Vec<u32> = Vec::new();
    let on_edge = |e: u32, v: &mut Vec<u32>| {
        let edge = &scene.adjacency.edges[e as usize];
        v.extend(edge.faces.iter().zip(&edge.wings).filter(|&(_, &w)| !side(w).is_zero()).map(|(&f, _)| f));
        edge.v
    };
    let at_vertex = |u: u32, v: &mut Vec<u32>| {
        v.extend(scene.adjacency.vertex_faces[u as usize].iter().copied().filter(|&f| {
            let mut others = scene.triangles[f as usize].iter().filter(|&&i| i != u).map(|&i| side(i));
            let (a, b) = (others.next(), others.next());
            a == b && a.is_some_and(|s| !s.is_zero())
        }))
    };
    match ev {
        PlanarEvent::Ve(e) => {
            let [a, b] = on_edge(e.edge, &mut v);
            at_vertex(a, &mut v);
            at_vertex(b, &mut v);
        }
        PlanarEvent::Ev(e) => at_vertex(e.vertex, &mut v),
        PlanarEvent::Evn(e) => {
            let [a, b] = on_edge(e.edge, &mut v);
            for u in [a, b, e.vertex] {
                at_vertex(u, &mut v);
            }
        }
    }
    v.sort_unstable();
    // (A face at two of these features holds the edge, or an endpoint and
    // the vertex: one of its other vertices lies in the plane.)
    debug_assert!(v.windows(2).all(|w| w[0] < w[1]), "an inert face is found once");
    v
}

/// Counts of a run that must not depend on accelerator, mode or thread count.
pub fn invariant_counts(r: &RunResult) -> BTreeMap<String, (u64, u64, u64)> {
    r.classes.iter().map(|(c, s)| (c.name().to_string(), (s.events, s.curves, s.faces_intersected))).collect()
}
