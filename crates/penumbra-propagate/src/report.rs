//! The JSON report (a stable schema: later work adds fields, never renames).
//!
//! ```text
//! { "scene": {"name", "triangles", "dropped_triangles", "light_vertices", "silhouette_edges", "warnings": [text]},
//!   "accel": {"name", "params", "build_seconds", "memory_bytes"},
//!   "predicates": "fast" | "exact", "threads": N, "receivers": "facing" | "all",
//!   "fallbacks": N, "reach": "whole" | "visible" (`faces_intersected` counts
//!   every face a wedge meets only with `whole`),
//!   "classes": { "VE": {"events", "curves", "faces_intersected", "faces_tested",
//!                       "pyramid_faces" (null without selection), "degenerate",
//!                       "refinement_steps",
//!                       "seconds", "skipped": {"<reason>": count}}, "EV": {…} },
//!   "lights": [ {"name", "vertices", "radiance", "skipped": null | "<reason>",
//!                "classes": {…as above, this light's}} ] }
//! ```
//!
//! `classes` is the sum over `lights` (with one light, the same).

use crate::RunResult;
use penumbra_accel::Accelerator;
use penumbra_events::SkipReason;
use penumbra_geom::Mode;
use penumbra_scene::{Receivers, Scene};
use serde::Serialize;
use serde::ser::SerializeMap;
use std::collections::BTreeMap;

/// Skip counts as a JSON object keyed by the reasons' names.
fn by_name<S: serde::Serializer>(m: &BTreeMap<SkipReason, u64>, s: S) -> Result<S::Ok, S::Error> {
    let mut out = s.serialize_map(Some(m.len()))?;
    for (k, v) in m {
        out.serialize_entry(k.name(), v)?;
    }
    out.end()
}

/// Statistics of one event class (DESIGN §9).
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct ClassStats {
    /// Feature combinations cast.
    pub events: u64,
    /// Curves produced after visibility.
    pub curves: u64,
    /// (event, face) pairs whose exact surface meets the closed face.
    pub faces_intersected: u64,
    /// (event, face) pairs the exact test ran on.
    pub faces_tested: u64,
    /// Faces returned by selection queries (`None` for classes without selection).
    pub pyramid_faces: Option<u64>,
    /// Events cast under a degenerate rule (0 for VE and EV).
    pub degenerate: u64,
    /// Bisection steps spent locating the parameters where the visible face
    /// changes (the cost of `--eee-tolerance`; 0 for planar classes).
    pub refinement_steps: u64,
    /// Wall time of the class, seconds.
    pub seconds: f64,
    /// Skipped combinations (or curves, for `receiver_faces_away`) by reason.
    #[serde(serialize_with = "by_name")]
    pub skipped: BTreeMap<SkipReason, u64>,
    /// EEE / EEEn with [`crate::Config::record_faces`]: the (event, face)
    /// pairs counted in `faces_intersected`, in event order (event indices of
    /// the class's enumeration for one light; a sum over lights holds every
    /// light's pairs). Empty otherwise; not in the JSON report.
    #[serde(skip)]
    pub faces_met: Vec<(u32, u32)>,
}

/// The scene part of the report.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SceneInfo {
    /// Name.
    pub name: String,
    /// Non-light triangles kept.
    pub triangles: usize,
    /// Zero-area triangles dropped at load.
    pub dropped_triangles: usize,
    /// Light vertices.
    pub light_vertices: usize,
    /// Silhouette edges.
    pub silhouette_edges: usize,
    /// What the loader corrected or ignored (`Scene::warnings`).
    pub warnings: Vec<String>,
}

/// The accelerator part of the report.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct AccelInfo {
    /// Name.
    pub name: String,
    /// Parameters.
    pub params: String,
    /// Build time, seconds.
    pub build_seconds: f64,
    /// Memory, bytes.
    pub memory_bytes: usize,
}

/// Classes in report order, serialised as a JSON object.
#[derive(Clone, Debug, PartialEq)]
pub struct Classes(pub Vec<(String, ClassStats)>);

impl Serialize for Classes {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let mut m = s.serialize_map(Some(self.0.len()))?;
        for (k, v) in &self.0 {
            m.serialize_entry(k, v)?;
        }
        m.end()
    }
}

/// One light's part of the report.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct LightInfo {
    /// Where it came from (`Scene::light_names`).
    pub name: String,
    /// Its vertices.
    pub vertices: usize,
    /// Its radiance.
    pub radiance: f64,
    /// Why it casts nothing, when it was skipped (see `LightRun::skipped`).
    pub skipped: Option<String>,
    /// Its statistics per class.
    pub classes: Classes,
}

/// One run's report.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Report {
    /// Scene facts.
    pub scene: SceneInfo,
    /// Accelerator facts.
    pub accel: AccelInfo,
    /// `fast` or `exact`.
    pub predicates: String,
    /// Worker threads.
    pub threads: usize,
    /// `facing` or `all`.
    pub receivers: String,
    /// Fast-mode filter fallbacks.
    pub fallbacks: u64,
    /// `whole` or `visible` ([`crate::Reach`]).
    pub reach: String,
    /// Per class statistics, summed over the lights.
    pub classes: Classes,
    /// Per light.
    pub lights: Vec<LightInfo>,
}

impl Report {
    /// Assembles a report.
    pub fn new(
        scene: &Scene,
        accel: &dyn Accelerator,
        build_seconds: f64,
        mode: Mode,
        receivers: Receivers,
        run: &RunResult,
    ) -> Report {
        Report {
            scene: SceneInfo {
                name: scene.name.clone(),
                triangles: scene.triangles.len(),
                dropped_triangles: scene.dropped_triangles,
                light_vertices: scene.light.vertices().len(),
                silhouette_edges: scene.silhouette_edges(),
                warnings: scene.warnings.clone(),
            },
            accel: AccelInfo {
                name: accel.name().to_string(),
                params: accel.params(),
                build_seconds,
                memory_bytes: accel.memory_bytes(),
            },
            predicates: mode.name().to_string(),
            threads: run.threads,
            receivers: receivers.name().to_string(),
            fallbacks: run.fallbacks,
            reach: run.reach.name().to_string(),
            classes: Classes(run.classes.iter().map(|(c, s)| (c.name().to_string(), s.clone())).collect()),
            lights: run
                .lights
                .iter()
                .enumerate()
                .map(|(k, l)| LightInfo {
                    name: scene.light_names.get(k).cloned().unwrap_or_default(),
                    vertices: scene.lights.get(k).map_or(0, |l| l.vertices().len()),
                    radiance: scene.lights.get(k).map_or(1.0, |l| l.radiance()),
                    skipped: l.skipped.map(String::from),
                    classes: Classes(l.classes.iter().map(|(c, s)| (c.name().to_string(), s.clone())).collect()),
                })
                .collect(),
        }
    }

    /// The report with every timing zeroed (for determinism checks).
    pub fn without_timings(&self) -> Report {
        let mut r = self.clone();
        r.accel.build_seconds = 0.0;
        for (_, s) in r.classes.0.iter_mut().chain(r.lights.iter_mut().flat_map(|l| l.classes.0.iter_mut())) {
            s.seconds = 0.0;
        }
        r
    }

    /// Pretty JSON.
    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).expect("reports serialise")
    }
}
