//! What the discontinuity mesh buys: the irradiance error of meshes shaded
//! exactly at their vertices and interpolated linearly, against the exact
//! backprojection at fixed random points of the receivers — the
//! discontinuity mesh, a uniform mesh of the same vertex count, and the
//! discontinuity mesh refined — with the time of meshing and of shading.

use crate::rng::Rng;
use crate::sweeps::{keys, legend_and_present, palette, register_font, si, sig};
use glam::DVec3;
use penumbra::accel::Accelerator;
use penumbra::mesh::shade::{Lighting, ShadeScratch, Shader};
use penumbra::mesh::{Mesh, MeshOptions, build_mesh};
use penumbra::propagate::Curve;
use penumbra::scene::Scene;
use plotters::prelude::*;
use rayon::prelude::*;
use serde::Serialize;
use std::fmt::Write as _;
use std::path::Path;
use std::time::Instant;

/// One mesh of the comparison.
#[derive(Clone, Debug, Serialize)]
pub struct MeshRow {
    /// What it is: `discontinuity`, `uniform`, `discontinuity, max-edge F`.
    pub mesh: String,
    pub vertices: usize,
    pub triangles: usize,
    /// Mean absolute irradiance error over the sample points.
    pub l1: f64,
    /// Largest absolute error.
    pub linf: f64,
    pub mesh_seconds: f64,
    pub shading_seconds: f64,
    /// Shading evaluations (vertices and triangle centroids) per second.
    pub evaluations_per_second: f64,
    /// Occluder candidates per evaluation.
    pub candidates_per_evaluation: f64,
}

/// The comparison on one scene.
#[derive(Clone, Debug, Serialize)]
pub struct MeshAccuracy {
    /// Sample points on the receivers.
    pub samples: usize,
    /// The largest exact irradiance among them (errors are also given
    /// relative to it).
    pub max_irradiance: f64,
    /// Seconds for the exact reference at the samples.
    pub reference_seconds: f64,
    pub rows: Vec<MeshRow>,
}

/// A point of a receiving face and its exact irradiance.
struct Sample {
    face: u32,
    p: DVec3,
    exact: f64,
}

/// `n` points uniformly by area over the faces whose front sees the light's
/// plane from in front of it (the receivers), from a fixed seed.
fn sample_points(scene: &Scene, n: usize) -> Vec<(u32, DVec3)> {
    let lv = scene.light.vertices();
    let faces: Vec<(u32, f64)> = (0..scene.triangles.len() as u32)
        .filter_map(|f| {
            let [a, b, cc] = scene.triangle(f);
            let nrm = (b - a).cross(cc - a);
            // Some light vertex in front of the face.
            lv.iter().any(|&v| nrm.dot(v - a) > 0.0).then_some((f, 0.5 * nrm.length()))
        })
        .collect();
    let total: f64 = faces.iter().map(|f| f.1).sum();
    let mut cum = Vec::with_capacity(faces.len());
    let mut acc = 0.0;
    for f in &faces {
        acc += f.1;
        cum.push(acc);
    }
    let mut rng = Rng::new(0x6d65_7368);
    (0..n)
        .map(|_| {
            let pick = rng.unit() * total;
            let f = faces[cum.partition_point(|&x| x < pick).min(faces.len() - 1)].0;
            let [a, b, cc] = scene.triangle(f);
            let (r1, r2) = (rng.unit().sqrt(), rng.unit());
            (f, a * (1.0 - r1) + b * (r1 * (1.0 - r2)) + cc * (r1 * r2))
        })
        .collect()
}

/// The mesh's linearly interpolated irradiance at `p` on face `f`: the
/// triangle of that face containing it (nearest by barycentric slack).
fn interpolate(mesh: &Mesh, by_face: &[Vec<u32>], lit: &Lighting, f: u32, p: DVec3) -> f64 {
    let mut best = (f64::NEG_INFINITY, 0.0);
    for &t in &by_face[f as usize] {
        let [a, b, c] = mesh.triangle(t as usize);
        let n = (b - a).cross(c - a);
        let d = n.length_squared();
        if d == 0.0 {
            continue;
        }
        let wa = (b - p).cross(c - p).dot(n) / d;
        let wb = (c - p).cross(a - p).dot(n) / d;
        let wc = 1.0 - wa - wb;
        let slack = wa.min(wb).min(wc);
        if slack > best.0 {
            let ids = mesh.triangles[t as usize];
            let e = [wa, wb, wc].iter().zip(ids).map(|(w, i)| w * lit.irradiance[i as usize]).sum();
            best = (slack, e);
            if slack >= 0.0 {
                break;
            }
        }
    }
    best.1
}

/// Builds, shades and measures one mesh.
fn measure(
    name: String,
    scene: &Scene,
    shader: &Shader,
    curves: &[Curve],
    opt: &MeshOptions,
    samples: &[Sample],
) -> Result<(MeshRow, Mesh, Lighting), String> {
    let t0 = Instant::now();
    let mesh = build_mesh(scene, curves, opt).map_err(|e| e.to_string())?;
    let mesh_seconds = t0.elapsed().as_secs_f64();
    let t1 = Instant::now();
    let lit = shader.shade_mesh(&mesh);
    let shading_seconds = t1.elapsed().as_secs_f64();
    let mut by_face = vec![Vec::new(); scene.triangles.len()];
    for (t, &f) in mesh.triangle_face.iter().enumerate() {
        by_face[f as usize].push(t as u32);
    }
    let errs: Vec<f64> =
        samples.par_iter().map(|s| (interpolate(&mesh, &by_face, &lit, s.face, s.p) - s.exact).abs()).collect();
    let row = MeshRow {
        mesh: name,
        vertices: mesh.vertices.len(),
        triangles: mesh.triangles.len(),
        l1: errs.iter().sum::<f64>() / errs.len() as f64,
        linf: errs.iter().copied().fold(0.0, f64::max),
        mesh_seconds,
        shading_seconds,
        evaluations_per_second: lit.evaluations as f64 / shading_seconds,
        candidates_per_evaluation: lit.candidates as f64 / lit.evaluations.max(1) as f64,
    };
    Ok((row, mesh, lit))
}

/// The comparison, and the picture of the discontinuity mesh beside the
/// uniform one written to `out/mesh_compare.png`.
pub fn run(
    scene: &Scene,
    accel: &dyn Accelerator,
    curves: &[Curve],
    quick: bool,
    out: &Path,
) -> Result<MeshAccuracy, String> {
    let shader = Shader::new(scene, accel).map_err(|e| e.to_string())?;
    let n = if quick { 2_000 } else { 20_000 };
    let t0 = Instant::now();
    let samples: Vec<Sample> = sample_points(scene, n)
        .into_par_iter()
        .map_init(ShadeScratch::default, |s, (face, p)| {
            let [a, b, c] = scene.triangle(face);
            let nrm = (b - a).cross(c - a).normalize();
            Sample { face, p, exact: shader.at(p, nrm, Some(face), None, s).irradiance }
        })
        .collect();
    let reference_seconds = t0.elapsed().as_secs_f64();
    let max_irradiance = samples.iter().map(|s| s.exact).fold(0.0, f64::max);
    let mut rows = Vec::new();
    let (dm, dm_mesh, dm_lit) =
        measure("discontinuity".into(), scene, &shader, curves, &MeshOptions::default(), &samples)?;
    // Uniform meshes (no curves, refined) of about each discontinuity mesh's
    // vertex count.
    let uniform_like = |target: usize| -> Result<MeshOptions, String> {
        let mut m = 0.05;
        let mut best = (f64::INFINITY, m);
        for _ in 0..8 {
            let opt = MeshOptions { max_edge: Some(m), ..MeshOptions::default() };
            let got = build_mesh(scene, &[], &opt).map_err(|e| e.to_string())?.vertices.len() as f64;
            let ratio = got / target as f64;
            if (ratio - 1.0).abs() < best.0 {
                best = ((ratio - 1.0).abs(), m);
            }
            if (ratio - 1.0).abs() < 0.03 {
                break;
            }
            m *= ratio.sqrt();
        }
        Ok(MeshOptions { max_edge: Some(best.1), ..MeshOptions::default() })
    };
    let uniform = uniform_like(dm.vertices)?;
    let (un, un_mesh, un_lit) = measure(
        format!("uniform, max-edge {}", sig(uniform.max_edge.unwrap_or(0.0))),
        scene,
        &shader,
        &[],
        &uniform,
        &samples,
    )?;
    rows.push(dm);
    rows.push(un);
    let refined: &[f64] = if quick { &[0.05] } else { &[0.05, 0.025, 0.0125] };
    for &m in refined {
        let opt = MeshOptions { max_edge: Some(m), ..MeshOptions::default() };
        let row = measure(format!("discontinuity, max-edge {m}"), scene, &shader, curves, &opt, &samples)?.0;
        let u = uniform_like(row.vertices)?;
        rows.push(row);
        let name = format!("uniform, max-edge {}", sig(u.max_edge.unwrap_or(0.0)));
        rows.push(measure(name, scene, &shader, &[], &u, &samples)?.0);
    }
    // The two pictures side by side.
    let view = match &scene.camera {
        Some(c) => penumbra::mesh::render::View::from_camera(c),
        None => penumbra::mesh::render::View::auto(scene, 800, 600),
    };
    let a = penumbra::mesh::render::render(&dm_mesh, Some(&dm_lit), &view, false);
    let b = penumbra::mesh::render::render(&un_mesh, Some(&un_lit), &view, false);
    let mut both = penumbra::mesh::image::RgbImage::new(a.width() + b.width(), a.height().max(b.height()));
    for (x, y, p) in a.enumerate_pixels() {
        both.put_pixel(x, y, *p);
    }
    for (x, y, p) in b.enumerate_pixels() {
        both.put_pixel(a.width() + x, y, *p);
    }
    std::fs::create_dir_all(out).map_err(|e| e.to_string())?;
    both.save(out.join("mesh_compare.png")).map_err(|e| e.to_string())?;
    Ok(MeshAccuracy { samples: samples.len(), max_irradiance, reference_seconds, rows })
}

/// The markdown table.
pub fn table(m: &MeshAccuracy) -> String {
    let mut s = format!(
        "## The discontinuity mesh against a uniform one\n\nIrradiance at {} fixed random points of the receivers, \
         interpolated linearly in each mesh's triangles, against the exact backprojection there \
         (reference: {:.2} s). Errors absolute and as a share of the largest irradiance ({}).\n\n\
         | mesh | vertices | triangles | L1 | L1 / max | L∞ | L∞ / max | meshing [s] | shading [s] | evaluations/s | candidates/evaluation |\n\
         |---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n",
        m.samples,
        m.reference_seconds,
        sig(m.max_irradiance)
    );
    for r in &m.rows {
        let _ = writeln!(
            s,
            "| {} | {} | {} | {:.3e} | {:.4}% | {:.3e} | {:.2}% | {:.3} | {:.2} | {:.0} | {:.1} |",
            r.mesh,
            r.vertices,
            r.triangles,
            r.l1,
            100.0 * r.l1 / m.max_irradiance,
            r.linf,
            100.0 * r.linf / m.max_irradiance,
            r.mesh_seconds,
            r.shading_seconds,
            r.evaluations_per_second,
            r.candidates_per_evaluation
        );
    }
    s
}

fn draw<DB: DrawingBackend>(root: DrawingArea<DB, plotters::coord::Shift>, m: &MeshAccuracy) -> Result<(), String>
where
    DB::ErrorType: 'static,
{
    let e = |x: DrawingAreaErrorKind<DB::ErrorType>| x.to_string();
    root.fill(&WHITE).map_err(e)?;
    let (v0, v1) =
        m.rows.iter().fold((f64::INFINITY, 0.0f64), |(a, b), r| (a.min(r.vertices as f64), b.max(r.vertices as f64)));
    let (e0, e1) = m.rows.iter().fold((f64::INFINITY, 0.0f64), |(a, b), r| (a.min(r.l1), b.max(r.linf)));
    let mut chart = ChartBuilder::on(&root)
        .caption("Irradiance error against mesh size", ("sans-serif", 22))
        .margin(14)
        .x_label_area_size(48)
        .y_label_area_size(80)
        .build_cartesian_2d(
            (v0 * 0.7..v1 * 1.4).log_scale().with_key_points(keys(v0 * 0.7, v1 * 1.4)),
            (e0 * 0.5..e1 * 2.0).log_scale().with_key_points(keys(e0 * 0.5, e1 * 2.0)),
        )
        .map_err(e)?;
    chart
        .configure_mesh()
        .x_desc("mesh vertices (log)")
        .y_desc("irradiance error (log)")
        .x_label_formatter(&|x| si(*x))
        .y_label_formatter(&|y| format!("{y:.1e}"))
        .label_style(("sans-serif", 14))
        .axis_desc_style(("sans-serif", 16))
        .draw()
        .map_err(e)?;
    let series = |pick: &dyn Fn(&MeshRow) -> bool, err: &dyn Fn(&MeshRow) -> f64| -> Vec<(f64, f64)> {
        m.rows.iter().filter(|r| pick(r)).map(|r| (r.vertices as f64, err(r))).collect()
    };
    let dm = |r: &MeshRow| r.mesh.starts_with("discontinuity");
    let un = |r: &MeshRow| r.mesh.starts_with("uniform");
    let l1 = |r: &MeshRow| r.l1;
    let linf = |r: &MeshRow| r.linf;
    for (i, (label, pick, err)) in [
        ("discontinuity mesh (and refined), L1", &dm as &dyn Fn(&MeshRow) -> bool, &l1 as &dyn Fn(&MeshRow) -> f64),
        ("discontinuity mesh (and refined), L∞", &dm, &linf),
        ("uniform mesh, L1", &un, &l1),
        ("uniform mesh, L∞", &un, &linf),
    ]
    .into_iter()
    .enumerate()
    {
        let c = palette(i / 2 * 3 + i % 2);
        let pts = series(pick, err);
        chart
            .draw_series(LineSeries::new(pts.clone(), c.stroke_width(2)).point_size(5))
            .map_err(e)?
            .label(label)
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 16, y)], c.stroke_width(2)));
        chart.draw_series(pts.iter().map(|&p| Circle::new(p, 5, c.filled()))).map_err(e)?;
    }
    legend_and_present(&mut chart, &root, SeriesLabelPosition::UpperRight)
}

/// Writes `mesh_accuracy.svg` and `.png`.
pub fn plots(out: &Path, m: &MeshAccuracy) -> Result<Vec<String>, String> {
    register_font();
    let svg = out.join("mesh_accuracy.svg");
    draw(SVGBackend::new(&svg, (1000, 680)).into_drawing_area(), m)?;
    let png = out.join("mesh_accuracy.png");
    draw(BitMapBackend::new(&png, (1000, 680)).into_drawing_area(), m)?;
    Ok([svg, png, out.join("mesh_compare.png")].iter().map(|p| p.display().to_string()).collect())
}
