//! VE + EV on the generated interior through every structure of `--accel all`
//! (table 2 of the paper), all five classes through the default structure
//! (one thread), each class alone through it (one thread), and VE and EV through it with either
//! `Reach` (one thread). Deterministic counters (tested faces) are printed next to the times.
//! Run: `cargo bench --bench structures`.

use criterion::{Criterion, criterion_group, criterion_main};
use penumbra::geom::Mode;
use penumbra::propagate::{Config, Reach, run};
use penumbra::scene::{ClassSpec, EventClass, Receivers};
use std::hint::black_box;
use std::path::Path;

/// The allocator of the `penumbra` binary, so that the timings here are its.
#[global_allocator]
static GLOBAL: mimalloc::MiMalloc = mimalloc::MiMalloc;

fn bench(c: &mut Criterion) {
    let scene = penumbra::scene::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/interior.toml")).unwrap();
    let tris = scene.triangle_positions();
    let cfg = |classes: ClassSpec| Config {
        classes,
        mode: Mode::Fast,
        receivers: Receivers::Facing,
        threads: Some(1),
        ..Config::default()
    };
    let ve_ev = cfg(ClassSpec::List(vec![EventClass::Ve, EventClass::Ev]));
    let mut g = c.benchmark_group("ve_ev_interior");
    g.sample_size(10);
    for spec in penumbra::structures::ALL {
        let a = penumbra::structures::build(spec, &tris).unwrap();
        let r = run(&scene, a.as_ref(), &ve_ev, None).unwrap();
        let tested: Vec<String> =
            r.classes.iter().map(|(c, s)| format!("{} tested {}", c.name(), s.faces_tested)).collect();
        eprintln!("{spec}: {}", tested.join(", "));
        g.bench_function(*spec, |b| b.iter(|| black_box(run(&scene, a.as_ref(), &ve_ev, None).unwrap())));
    }
    g.finish();

    // All five classes, one thread, the default structure (built once: its
    // build time is a few milliseconds, reported by `penumbra run`).
    let all = cfg(ClassSpec::List(EventClass::ALL.to_vec()));
    let a = penumbra::structures::build(penumbra::structures::DEFAULT, &tris).unwrap();
    let r = run(&scene, a.as_ref(), &all, None).unwrap();
    assert_eq!(r.classes.len(), 5, "the interior's polygon light casts all five classes");
    let mut g = c.benchmark_group("all_classes_interior_1thread");
    g.sample_size(10);
    g.bench_function(penumbra::structures::DEFAULT, |b| {
        b.iter(|| black_box(run(&scene, a.as_ref(), &all, None).unwrap()))
    });
    g.finish();

    // Each class alone, one thread, the default structure.
    let mut g = c.benchmark_group("per_class_interior_1thread");
    g.sample_size(10);
    for class in EventClass::ALL {
        let one = cfg(ClassSpec::List(vec![class]));
        let r = run(&scene, a.as_ref(), &one, None).unwrap();
        let s = r.class(class).expect("the class ran");
        eprintln!("{}: tested {}, intersected {}", class.name(), s.faces_tested, s.faces_intersected);
        g.bench_function(class.name(), |b| b.iter(|| black_box(run(&scene, a.as_ref(), &one, None).unwrap())));
    }
    g.finish();

    // VE and EV with the whole and the visible reach, one thread, the
    // default structure.
    let mut g = c.benchmark_group("reach_interior_1thread");
    g.sample_size(10);
    for class in [EventClass::Ve, EventClass::Ev] {
        for reach in [Reach::Whole, Reach::Visible] {
            let one = Config { reach, ..cfg(ClassSpec::List(vec![class])) };
            let r = run(&scene, a.as_ref(), &one, None).unwrap();
            let s = r.class(class).expect("the class ran");
            eprintln!("{} {}: tested {}, curves {}", class.name(), reach.name(), s.faces_tested, s.curves);
            g.bench_function(format!("{}_{}", class.name(), reach.name()), |b| {
                b.iter(|| black_box(run(&scene, a.as_ref(), &one, None).unwrap()))
            });
        }
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
