//! Brute-force VE + EV propagation on the generated interior (the paper's
//! table 2 job). Throughput is in events, so criterion prints events/s.
//! Run: `cargo bench --bench propagate`.

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use penumbra::accel::BruteForce;
use penumbra::geom::Mode;
use penumbra::propagate::{Config, run};
use penumbra::scene::{ClassSpec, EventClass, Receivers};
use std::hint::black_box;
use std::path::Path;

/// The allocator of the `penumbra` binary, so that the timings here are its.
#[global_allocator]
static GLOBAL: mimalloc::MiMalloc = mimalloc::MiMalloc;

fn bench(c: &mut Criterion) {
    let scene = penumbra::scene::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/interior.toml")).unwrap();
    let tris = scene.triangle_positions();
    let bf = BruteForce::build(&tris);
    let mut g = c.benchmark_group("brute_ve_ev_interior");
    g.sample_size(10);
    for (mode, threads) in [(Mode::Fast, 1), (Mode::Fast, 2)] {
        let cfg = Config {
            classes: ClassSpec::List(vec![EventClass::Ve, EventClass::Ev]),
            mode,
            receivers: Receivers::Facing,
            threads: Some(threads),
            ..Config::default()
        };
        let events: u64 = run(&scene, &bf, &cfg, None).unwrap().classes.iter().map(|(_, s)| s.events).sum();
        g.throughput(Throughput::Elements(events));
        g.bench_function(format!("{}_{}threads", mode.name(), threads), |b| {
            b.iter(|| black_box(run(black_box(&scene), &bf, &cfg, None).unwrap()))
        });
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
