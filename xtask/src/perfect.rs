//! compare's perfect-culling row: the driver run through the faces each event's
//! exact test needs, recorded beforehand by brute force
//! ([`penumbra::propagate::exact_candidates`] for the wedges of VE, EV and EVn,
//! [`penumbra::propagate::exact_volume_candidates`] for the volumes of EEE, EVn
//! and EEEn: the selection's, the shafts, the occluder volumes).
//!
//! [`Recorded`] answers a query with the faces recorded for it, found by the
//! query's exact bits, so a run through it pays for the exact tests of the
//! faces that matter and the visibility, and almost nothing for the query.
//! Its time is what any structure's time tends to as its culling becomes
//! perfect and its query free: brute force's time over it bounds the
//! speed-up any structure can reach with this exact test. It is a measuring
//! device, not a structure: it does not keep the `Accelerator` contract for
//! other queries (a face meeting a query's floating-point region but not the
//! exact surface is not returned), and it answers an unrecorded query with
//! every face (counted: [`Recorded::take_misses`]).

use penumbra::accel::{Accelerator, ConvexVolume, InvalidStructure, QueryStats, Scratch, WedgeQuery, check_count};
use penumbra::events::SelectionCandidates;
use penumbra::propagate::ExactCandidates;
use std::collections::HashMap;
use std::sync::atomic::{AtomicU64, Ordering};

/// The recorded candidates of every query, by the query's bits.
pub struct Recorded {
    faces: HashMap<Vec<u64>, Vec<u32>>,
    volumes: HashMap<Vec<u64>, Vec<u32>>,
    n: u32,
    misses: AtomicU64,
}

fn bits(p: &penumbra::geom::Plane) -> [u64; 4] {
    [p.n.x, p.n.y, p.n.z, p.d].map(f64::to_bits)
}

/// A volume's planes as bits: equal keys, bit-identical volumes.
fn volume_key(v: &ConvexVolume) -> Vec<u64> {
    v.planes.iter().flat_map(bits).collect()
}

/// A query's planes as bits: equal keys, bit-identical queries.
fn key(q: &WedgeQuery) -> Vec<u64> {
    let mut k = Vec::with_capacity(4 + q.regions.iter().map(|r| 4 * r.len() + 1).sum::<usize>());
    k.extend(bits(&q.plane));
    for region in &q.regions {
        k.extend(region.iter().flat_map(bits));
        // (The region's end, so that regions split differently differ.)
        k.push(u64::MAX);
    }
    k
}

impl Recorded {
    /// From the recorded candidates of a scene with `n` faces. Events with
    /// bit-identical queries share the union of their faces (still every face
    /// each one needs).
    /// Bit-identical volumes likewise.
    pub fn new(
        n: u32,
        recorded: impl IntoIterator<Item = ExactCandidates>,
        volumes: impl IntoIterator<Item = SelectionCandidates>,
    ) -> Recorded {
        let mut faces: HashMap<Vec<u64>, Vec<u32>> = HashMap::new();
        for c in recorded {
            faces.entry(key(&c.query)).or_default().extend(c.faces);
        }
        let mut vols: HashMap<Vec<u64>, Vec<u32>> = HashMap::new();
        for c in volumes {
            vols.entry(volume_key(&c.query)).or_default().extend(c.faces);
        }
        for v in faces.values_mut().chain(vols.values_mut()) {
            v.sort_unstable();
            v.dedup();
        }
        Recorded { faces, volumes: vols, n, misses: AtomicU64::new(0) }
    }

    /// Queries answered with every face since the last call, because nothing
    /// was recorded for them.
    pub fn take_misses(&self) -> u64 {
        self.misses.swap(0, Ordering::Relaxed)
    }
}

impl Accelerator for Recorded {
    fn faces(&self) -> usize {
        self.n as usize
    }
    fn validate(&self, tris: &[[glam::DVec3; 3]]) -> Result<(), InvalidStructure> {
        check_count(self, tris)?;
        match self.faces.values().chain(self.volumes.values()).flatten().find(|&&f| f >= self.n) {
            Some(f) => {
                Err(InvalidStructure { structure: self.name(), detail: format!("recorded face {f} of {}", self.n) })
            }
            None => Ok(()),
        }
    }
    fn name(&self) -> &'static str {
        "perfect"
    }
    fn params(&self) -> String {
        "recorded".into()
    }
    fn memory_bytes(&self) -> usize {
        self.faces.iter().chain(&self.volumes).map(|(k, v)| 8 * k.len() + 4 * v.len() + 64).sum()
    }
    fn query_wedge(&self, q: &WedgeQuery, _s: &mut Scratch, out: &mut Vec<u32>, stats: &mut QueryStats) {
        self.answer(self.faces.get(&key(q)), out, stats);
    }
    fn query_volume(&self, q: &ConvexVolume, _s: &mut Scratch, out: &mut Vec<u32>, stats: &mut QueryStats) {
        self.answer(self.volumes.get(&volume_key(q)), out, stats);
    }
}

impl Recorded {
    /// A query's answer: its recorded faces, else (a miss, counted) every face.
    fn answer(&self, recorded: Option<&Vec<u32>>, out: &mut Vec<u32>, stats: &mut QueryStats) {
        let before = out.len();
        match recorded {
            Some(f) => out.extend_from_slice(f),
            None => {
                self.misses.fetch_add(1, Ordering::Relaxed);
                out.extend(0..self.n);
            }
        }
        stats.nodes_visited += 1;
        stats.faces_returned += (out.len() - before) as u64;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use penumbra::geom::Plane;
    use penumbra::propagate::{Config, exact_candidates, invariant_counts, run};
    use penumbra::scene::{ClassSpec, EventClass};

    fn query(d: f64, regions: &[&[f64]]) -> WedgeQuery {
        let p = |d: f64| Plane { n: glam::DVec3::Z, d };
        WedgeQuery { plane: p(d), regions: regions.iter().map(|r| r.iter().map(|&d| p(d)).collect()).collect() }
    }

    #[test]
    fn queries_are_told_apart_by_every_plane_and_region_split() {
        let (a, b) = (query(1.0, &[&[1.0, 2.0], &[3.0]]), query(1.0, &[&[1.0], &[2.0, 3.0]]));
        assert_ne!(key(&a), key(&b));
        assert_ne!(key(&a), key(&query(1.0, &[&[1.0, 2.0], &[3.5]])));
        assert_eq!(key(&a), key(&a.clone()));
        let vol = |d: f64| ConvexVolume { planes: vec![Plane { n: glam::DVec3::X, d }] };
        let rec = Recorded::new(
            9,
            [
                ExactCandidates { query: a.clone(), faces: vec![4, 1] },
                ExactCandidates { query: a.clone(), faces: vec![1, 7] },
                ExactCandidates { query: b.clone(), faces: vec![2] },
            ],
            [
                SelectionCandidates { query: vol(1.0), faces: vec![3] },
                SelectionCandidates { query: vol(1.0), faces: vec![] },
                SelectionCandidates { query: vol(2.0), faces: vec![] },
            ],
        );
        let ask_volume = |v: &ConvexVolume| {
            let mut out = Vec::new();
            rec.query_volume(v, &mut Scratch::default(), &mut out, &mut QueryStats::default());
            out
        };
        assert_eq!(ask_volume(&vol(1.0)), [3]);
        assert_eq!(ask_volume(&vol(2.0)), [0u32; 0]);
        assert_eq!(rec.take_misses(), 0);
        assert_eq!(ask_volume(&vol(1.5)).len(), 9);
        assert_eq!(rec.take_misses(), 1);
        let ask = |q: &WedgeQuery| {
            let mut out = Vec::new();
            rec.query_wedge(q, &mut Scratch::default(), &mut out, &mut QueryStats::default());
            out
        };
        assert_eq!(ask(&a), [1, 4, 7]);
        assert_eq!(ask(&b), [2]);
        assert_eq!(rec.take_misses(), 0);
        assert_eq!(ask(&query(0.0, &[])), (0..9).collect::<Vec<u32>>());
        assert_eq!(rec.take_misses(), 1);
    }

    /// The recorded faces are all that matter: the driver through them gives
    /// brute force's curves and counts for every class, asks no unrecorded
    /// query, and tests no more faces than the tightest structure.
    #[test]
    fn recorded_candidates_give_brute_forces_result() {
        for name in ["cornell_box", "general", "tetra"] {
            recorded_candidates_of(name, &EventClass::ALL);
        }
        // (The interior's selection forms EEEn triples through queries of
        // every rank: the one that must receive the faces matters there.)
        recorded_candidates_of("interior", &[EventClass::Evn, EventClass::Eeen]);
    }

    fn recorded_candidates_of(name: &str, classes: &[EventClass]) {
        use penumbra::propagate::exact_volume_candidates;
        let scene = penumbra::scene::load(&crate::root().join(format!("scenes/{name}.toml"))).unwrap();
        let pred = penumbra::geom::Predicates::new(penumbra::geom::Mode::Fast);
        let cfg = Config { classes: ClassSpec::List(classes.to_vec()), threads: Some(2), ..Config::default() };
        let (brute, _) = penumbra_cli::build_accel("brute", &scene).unwrap();
        let b = run(&scene, brute.as_ref(), &Config { record_faces: true, ..cfg.clone() }, None).unwrap();
        let wedges: Vec<ExactCandidates> = [EventClass::Ve, EventClass::Ev, EventClass::Evn]
            .iter()
            .filter(|c| classes.contains(c))
            .flat_map(|&c| exact_candidates(&scene, c, &pred).unwrap())
            .collect();
        assert!(wedges.iter().any(|c| !c.faces.is_empty()));
        let volumes: Vec<SelectionCandidates> = [EventClass::Eee, EventClass::Evn, EventClass::Eeen]
            .iter()
            .filter(|c| classes.contains(c))
            .flat_map(|&c| exact_volume_candidates(&scene, c, &pred, b.class(c).unwrap()).unwrap())
            .collect();
        let perfect = Recorded::new(scene.triangles.len() as u32, wedges, volumes);
        let (tight, _) = penumbra_cli::build_accel("kdop:k=6,refine=1", &scene).unwrap();
        let [p, t] = [&perfect as &dyn Accelerator, tight.as_ref()].map(|a| run(&scene, a, &cfg, None).unwrap());
        assert_eq!(perfect.take_misses(), 0, "{name}");
        assert_eq!(invariant_counts(&p), invariant_counts(&b), "{name}");
        assert!(p.curves == b.curves, "{name}");
        for ((c, ps), (_, ts)) in p.classes.iter().zip(&t.classes) {
            assert!(ps.faces_tested <= ts.faces_tested, "{name} {c:?}: {} > {}", ps.faces_tested, ts.faces_tested);
            assert!(ps.faces_tested >= ps.faces_intersected, "{c:?}");
            if let (Some(pp), Some(tp)) = (ps.pyramid_faces, ts.pyramid_faces) {
                assert!(pp <= tp, "{c:?}: selection {pp} > {tp}");
            }
        }
        assert!(matches!(
            exact_candidates(&scene, EventClass::Eee, &pred),
            Err(penumbra::propagate::PropagateError::NotPlanar(EventClass::Eee))
        ));
        if !classes.contains(&EventClass::Eee) {
            return;
        }
        // Faces met that were not recorded are refused, not read as none.
        let unrecorded = run(&scene, brute.as_ref(), &cfg, None).unwrap();
        assert!(matches!(
            exact_volume_candidates(&scene, EventClass::Eee, &pred, unrecorded.class(EventClass::Eee).unwrap()),
            Err(penumbra::propagate::PropagateError::FacesNotRecorded(EventClass::Eee))
        ));
    }
}
