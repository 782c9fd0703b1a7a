//! Mesh files: PLY (binary little-endian or ASCII) and OBJ with vertex
//! colours, and the tone mapping of irradiance to grey levels.
//!
//! PLY schema:
//!
//! ```text
//! element vertex N: double x, y, z; double irradiance; uchar red, green, blue
//! element face M:   list uchar int vertex_indices; int source_face; uchar region
//! ```
//!
//! `source_face` is the triangle's face in the input (see
//! `Scene::source_faces`); `region` is 0 umbra, 1 penumbra, 2 lit (at the
//! triangle's centroid; 255 when the mesh was not shaded; with several
//! lights, their combination — umbra of all, lit by all, else penumbra —
//! followed by `uchar region_0 … region_{L-1}`, each light's). A header comment
//! `comment object NAME source_faces A-B[,C-D…]` per named input object says
//! which input faces it holds.

use crate::Mesh;
use crate::shade::Lighting;

/// PLY encodings.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PlyFormat {
    /// Binary little-endian (compact, exact doubles).
    Binary,
    /// ASCII (readable; doubles printed to round-trip).
    Ascii,
}

/// Maps irradiance to display grey levels: linear up to `white`, then the
/// sRGB-like gamma 1/2.2, clamped.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ToneMap {
    /// The irradiance shown white.
    pub white: f64,
}

impl ToneMap {
    /// White at the 99th percentile of the values (so a few vertices next to
    /// the light do not darken everything else); 1 when every value is 0.
    pub fn auto(values: &[f64]) -> ToneMap {
        let mut v: Vec<f64> = values.iter().copied().filter(|x| x.is_finite() && *x > 0.0).collect();
        if v.is_empty() {
            return ToneMap { white: 1.0 };
        }
        v.sort_by(f64::total_cmp);
        let white = v[((v.len() - 1) as f64 * 0.99) as usize];
        ToneMap { white: if white > 0.0 { white } else { 1.0 } }
    }

    /// The grey level of `e` in [0, 1].
    pub fn level(&self, e: f64) -> f64 {
        (e / self.white).clamp(0.0, 1.0).powf(1.0 / 2.2)
    }

    /// The grey level of `e` as a byte.
    pub fn byte(&self, e: f64) -> u8 {
        (self.level(e) * 255.0).round() as u8
    }
}

fn irradiance_of(mesh: &Mesh, lit: Option<&Lighting>) -> Vec<f64> {
    match lit {
        Some(l) => l.irradiance.clone(),
        None => vec![0.0; mesh.vertices.len()],
    }
}

/// `comment object NAME source_faces A-B,…` per named object: the input faces
/// of its triangles as ranges (PLY comments may sit anywhere in the header).
fn object_comments(mesh: &Mesh) -> String {
    let mut faces: Vec<Vec<u32>> = vec![Vec::new(); mesh.object_names.len()];
    for (t, &o) in mesh.source_object.iter().enumerate() {
        faces[o as usize].push(mesh.source_face[t]);
    }
    let mut s = String::new();
    for (name, mut f) in mesh.object_names.iter().zip(faces) {
        if name.is_empty() || f.is_empty() {
            continue;
        }
        f.sort_unstable();
        f.dedup();
        let mut ranges: Vec<String> = Vec::new();
        let mut k = 0;
        while k < f.len() {
            let mut j = k;
            while j + 1 < f.len() && f[j + 1] == f[j] + 1 {
                j += 1;
            }
            ranges.push(if j == k { f[k].to_string() } else { format!("{}-{}", f[k], f[j]) });
            k = j + 1;
        }
        s.push_str(&format!(
            "comment object {} source_faces {}\n",
            name.replace(char::is_whitespace, "_"),
            ranges.join(",")
        ));
    }
    s
}

/// The mesh as a PLY file.
pub fn ply(mesh: &Mesh, lit: Option<&Lighting>, format: PlyFormat) -> Vec<u8> {
    let e = irradiance_of(mesh, lit);
    let tone = ToneMap::auto(&e);
    let region = |t: usize| lit.map_or(255u8, |l| l.region[t] as u8);
    // With several lights, each light's region after the combined one.
    let per_light: &[Vec<crate::shade::Region>] = lit.map_or(&[], |l| &l.light_regions);
    let light_props: String = (0..per_light.len()).map(|k| format!("property uchar region_{k}\n")).collect();
    let mut out = Vec::new();
    let enc = match format {
        PlyFormat::Binary => "binary_little_endian",
        PlyFormat::Ascii => "ascii",
    };
    out.extend_from_slice(
        format!(
            "ply\nformat {enc} 1.0\ncomment penumbra discontinuity mesh; region 0 umbra, 1 penumbra, 2 lit, 255 unshaded\n\
             element vertex {}\nproperty double x\nproperty double y\nproperty double z\nproperty double irradiance\n\
             property uchar red\nproperty uchar green\nproperty uchar blue\nelement face {}\n\
             {}property list uchar int vertex_indices\nproperty int source_face\nproperty uchar region\n{}end_header\n",
            mesh.vertices.len(),
            mesh.triangles.len(),
            object_comments(mesh),
            light_props,
        )
        .as_bytes(),
    );
    match format {
        PlyFormat::Binary => {
            for (i, p) in mesh.vertices.iter().enumerate() {
                for x in [p.x, p.y, p.z, e[i]] {
                    out.extend_from_slice(&x.to_le_bytes());
                }
                let g = tone.byte(e[i]);
                out.extend_from_slice(&[g, g, g]);
            }
            for (t, tri) in mesh.triangles.iter().enumerate() {
                out.push(3);
                for &i in tri {
                    out.extend_from_slice(&(i as i32).to_le_bytes());
                }
                out.extend_from_slice(&(mesh.source_face[t] as i32).to_le_bytes());
                out.push(region(t));
                out.extend(per_light.iter().map(|r| r[t] as u8));
            }
        }
        PlyFormat::Ascii => {
            let mut s = String::new();
            for (i, p) in mesh.vertices.iter().enumerate() {
                let g = tone.byte(e[i]);
                s.push_str(&format!("{:?} {:?} {:?} {:?} {g} {g} {g}\n", p.x, p.y, p.z, e[i]));
            }
            for (t, tri) in mesh.triangles.iter().enumerate() {
                s.push_str(&format!("3 {} {} {} {} {}", tri[0], tri[1], tri[2], mesh.source_face[t], region(t)));
                for r in per_light {
                    s.push_str(&format!(" {}", r[t] as u8));
                }
                s.push('\n');
            }
            out.extend_from_slice(s.as_bytes());
        }
    }
    out
}

/// The mesh as an OBJ file, lit: with vertex colours (`v x y z r g b`,
/// r g b the tone-mapped irradiance in [0, 1]); unlit: plain `v x y z`. A
/// comment `# source_face K` before each run of triangles names their input
/// face, and a `g NAME` line their input object wherever it changes.
pub fn obj(mesh: &Mesh, lit: Option<&Lighting>) -> String {
    let e = irradiance_of(mesh, lit);
    let tone = ToneMap::auto(&e);
    let mut s = format!(
        "# penumbra discontinuity mesh: {} vertices, {} triangles{}\n",
        mesh.vertices.len(),
        mesh.triangles.len(),
        if lit.is_some() { "; vertex colour = tone-mapped irradiance" } else { ", unshaded" }
    );
    for (i, p) in mesh.vertices.iter().enumerate() {
        if lit.is_some() {
            let g = tone.level(e[i]);
            s.push_str(&format!("v {:?} {:?} {:?} {g:.6} {g:.6} {g:.6}\n", p.x, p.y, p.z));
        } else {
            s.push_str(&format!("v {:?} {:?} {:?}\n", p.x, p.y, p.z));
        }
    }
    let mut last = None;
    let mut last_object = None;
    for (t, tri) in mesh.triangles.iter().enumerate() {
        let object = mesh.source_object.get(t).and_then(|&o| mesh.object_names.get(o as usize));
        if let Some(name) = object
            && !name.is_empty()
            && last_object != Some(name)
        {
            s.push_str(&format!("g {}\n", name.replace(char::is_whitespace, "_")));
            last_object = Some(name);
        }
        if last != Some(mesh.source_face[t]) {
            s.push_str(&format!("# source_face {}\n", mesh.source_face[t]));
            last = Some(mesh.source_face[t]);
        }
        s.push_str(&format!("f {} {} {}\n", tri[0] + 1, tri[1] + 1, tri[2] + 1));
    }
    s
}
