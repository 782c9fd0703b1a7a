//! VE + EV on the generated interior through every structure of `--accel all`
//! (table 2 of the paper). Deterministic counters (tested faces) are printed
//! next to the times. Run: `cargo bench --bench structures`.

use criterion::{Criterion, criterion_group, criterion_main};
use penumbra::geom::Mode;
use penumbra::propagate::{Config, run};
use penumbra::scene::{ClassSpec, Receivers};
use std::hint::black_box;
use std::path::Path;

fn bench(c: &mut Criterion) {
    let scene = penumbra::scene::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/interior.toml")).unwrap();
    let tris: Vec<_> = (0..scene.triangles.len() as u32).map(|f| scene.triangle(f)).collect();
    let cfg = Config {
        classes: ClassSpec::Auto,
        mode: Mode::Fast,
        receivers: Receivers::Facing,
        threads: Some(1),
        ..Config::default()
    };
    let mut g = c.benchmark_group("ve_ev_interior");
    g.sample_size(10);
    for spec in penumbra::structures::ALL {
        let a = penumbra::structures::build(spec, &tris).unwrap();
        let r = run(&scene, a.as_ref(), &cfg, None).unwrap();
        let tested: Vec<String> =
            r.classes.iter().map(|(c, s)| format!("{} tested {}", c.name(), s.faces_tested)).collect();
        eprintln!("{spec}: {}", tested.join(", "));
        g.bench_function(*spec, |b| b.iter(|| black_box(run(&scene, a.as_ref(), &cfg, None).unwrap())));
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
