//! The discontinuity mesh of the generated interior, all five classes: the
//! whole job (classes, mesh, exact shading) and the mesh and the shading
//! alone, on 2 threads. Throughput of the shading is in evaluations
//! (vertices and triangle centroids). Run: `cargo bench --bench mesh`.

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use penumbra::mesh::shade::Shader;
use penumbra::mesh::{MeshOptions, build_mesh};
use penumbra::propagate::{Config, run};
use std::hint::black_box;
use std::path::Path;

/// The allocator of the `penumbra` binary, so that the timings here are its.
#[global_allocator]
static GLOBAL: mimalloc::MiMalloc = mimalloc::MiMalloc;

fn bench(c: &mut Criterion) {
    let scene = penumbra::scene::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/interior.toml")).unwrap();
    let tris = scene.triangle_positions();
    let accel = penumbra::structures::build(penumbra::structures::DEFAULT, &tris).unwrap();
    let cfg = Config { classes: "all".parse().unwrap(), threads: Some(2), ..Config::default() };
    let pool = rayon::ThreadPoolBuilder::new().num_threads(2).build().unwrap();
    let opt = MeshOptions::default();
    let curves = run(&scene, accel.as_ref(), &cfg, None).unwrap().curves;
    let mesh = pool.install(|| build_mesh(&scene, &curves, &opt).unwrap());
    let shader = Shader::new(&scene, accel.as_ref()).unwrap();
    let evaluations = (mesh.vertices.len() + mesh.triangles.len()) as u64;
    let mut g = c.benchmark_group("mesh_interior_2threads");
    g.sample_size(10);
    g.bench_function("classes_mesh_shading", |b| {
        b.iter(|| {
            let r = run(black_box(&scene), accel.as_ref(), &cfg, None).unwrap();
            pool.install(|| {
                let m = build_mesh(&scene, &r.curves, &opt).unwrap();
                black_box(shader.shade_mesh(&m))
            })
        })
    });
    g.bench_function("mesh", |b| b.iter(|| pool.install(|| black_box(build_mesh(&scene, &curves, &opt).unwrap()))));
    g.throughput(Throughput::Elements(evaluations));
    g.bench_function("shading", |b| b.iter(|| pool.install(|| black_box(shader.shade_mesh(&mesh)))));
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
