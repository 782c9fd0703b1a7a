//! OBJ reading: a line-by-line pre-scan that reports malformed input with its
//! line number (tobj's errors carry none) and records which faces belong to an
//! `o` or `g` named `light`, then tobj for the mesh itself.

use crate::error::SceneError;
use glam::DVec3;
use std::path::Path;

/// Smallest nonzero coordinate magnitude accepted: below it, degree-12
/// predicate products could underflow and exactness would be lost.
pub const MIN_COORD: f64 = 1.164_153_218_269_348_1e-10; // 2^-33
/// Largest coordinate magnitude accepted (overflow guard for exact products).
pub const MAX_COORD: f64 = 18_446_744_073_709_551_616.0; // 2^64

/// Checks one coordinate against the supported range.
pub fn coordinate_ok(x: f64) -> bool {
    x == 0.0 || (MIN_COORD..=MAX_COORD).contains(&x.abs())
}

/// The triangles of an OBJ file, split into light and non-light ones.
#[derive(Debug, Default)]
pub struct ObjMesh {
    /// Non-light triangles, in file order.
    pub triangles: Vec<[DVec3; 3]>,
    /// Per non-light triangle: its index among all the file's triangles
    /// (file order after fan triangulation of polygons, light triangles counted).
    pub file_index: Vec<u32>,
    /// Per non-light triangle: its emissive material's radiance (the mean of
    /// the MTL `Ke`), when its material emits.
    pub emission: Vec<Option<f64>>,
    /// Per non-light triangle: the name of its `o`/`g` model.
    pub model: Vec<u32>,
    /// The model names `model` indexes.
    pub model_names: Vec<String>,
    /// Light triangles (faces under an `o` or `g` whose name selects it as a
    /// light, see [`LightNames`]; after [`ObjMesh::take_emissive_lights`] also
    /// the faces of emissive materials).
    pub light_triangles: Vec<[DVec3; 3]>,
    /// Per light triangle: its model (an index into `model_names`).
    pub light_model: Vec<u32>,
    /// Per light triangle: its emissive material's radiance, if any.
    pub light_emission: Vec<Option<f64>>,
    /// Per model name: the line of the `o`/`g` statement that first named it
    /// (0 before any).
    pub model_lines: Vec<usize>,
    /// Total number of triangles in the file.
    pub faces: usize,
    /// What was ignored while reading, each naming its line.
    pub warnings: Vec<String>,
}

impl ObjMesh {
    /// Moves every emissive non-light triangle (a face whose MTL material has
    /// a non-zero `Ke`) into `light_triangles`, with its model and radiance.
    pub fn take_emissive_lights(&mut self) {
        let mut keep = Vec::with_capacity(self.triangles.len());
        for i in 0..self.triangles.len() {
            match self.emission[i] {
                Some(r) => {
                    self.light_triangles.push(self.triangles[i]);
                    self.light_model.push(self.model[i]);
                    self.light_emission.push(Some(r));
                }
                None => keep.push(i),
            }
        }
        let pick = |v: &[u32]| keep.iter().map(|&i| v[i]).collect::<Vec<u32>>();
        self.triangles = keep.iter().map(|&i| self.triangles[i]).collect();
        self.file_index = pick(&self.file_index);
        self.model = pick(&self.model);
        self.emission = keep.iter().map(|_| None).collect();
    }

    /// The name and line of model `m` as messages give it: "`NAME` (line L)".
    pub fn describe_model(&self, m: u32) -> String {
        let name = self.model_names.get(m as usize).map_or("", String::as_str);
        match self.model_lines.get(m as usize) {
            Some(&l) if l > 0 => format!("`{name}` (line {l})"),
            _ => format!("`{name}`"),
        }
    }
}

/// Which `o`/`g` names mark light faces.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum LightNames {
    /// Every name starting with this (a bare OBJ: `light`, `light_2`, `lights`, …).
    Prefix(String),
    /// Exactly these names (a manifest's `object`s).
    Exact(Vec<String>),
}

impl LightNames {
    /// Whether `name` marks light faces.
    pub fn matches(&self, name: &str) -> bool {
        match self {
            LightNames::Prefix(p) => name.starts_with(p.as_str()),
            LightNames::Exact(v) => v.iter().any(|n| n == name),
        }
    }

    /// For messages: which names were looked for.
    pub fn describe(&self) -> String {
        match self {
            LightNames::Prefix(p) => format!("an object or group whose name starts with `{p}`"),
            LightNames::Exact(v) => {
                format!(
                    "an object or group named {}",
                    v.iter().map(|n| format!("`{n}`")).collect::<Vec<_>>().join(" or ")
                )
            }
        }
    }
}

struct Prescan {
    /// Per tobj model, in order: whether its faces are light faces.
    model_is_light: Vec<bool>,
    /// Per `o`/`g` name: the line that first named it.
    name_lines: Vec<(String, usize)>,
    /// Lines tobj would reject although they carry no geometry (a `usemtl`
    /// or `mtllib` without a name, as some exporters write): blanked before
    /// parsing, each reported.
    blank: Vec<usize>,
    /// Vertex lines rewritten with coordinates far below the scene's
    /// resolution (float noise such as `1e-17` in a unit-scale file) set to
    /// 0: (line, new text), in line order.
    rewrite: Vec<(usize, String)>,
    /// How many coordinates were set to 0, and the first (line, value).
    snapped: Option<(usize, usize, String)>,
    /// Statements ignored (smoothing groups, free-form curves, …), each
    /// with the first line it appears on.
    ignored: Vec<(String, usize)>,
}

fn parse_err(path: &Path, line: usize, message: impl Into<String>) -> SceneError {
    SceneError::ObjParse { path: path.to_path_buf(), line, message: message.into() }
}

fn prescan(path: &Path, bytes: &[u8], names: &LightNames) -> Result<Prescan, SceneError> {
    let mut nverts: i64 = 0;
    let (mut ntex, mut nnorm): (i64, i64) = (0, 0);
    let mut cur_o: Option<String> = None;
    let mut cur_g: Option<String> = None;
    let mut faces_in_model = 0usize;
    let mut light_in_model = false;
    let mut model_is_light = Vec::new();
    let mut name_lines: Vec<(String, usize)> = Vec::new();
    let mut blank = Vec::new();
    // Statements that carry no geometry penumbra uses, first line of each.
    let mut ignored: Vec<(String, usize)> = Vec::new();
    let mut max_abs = 0.0f64;
    // Coordinates 0 < |x| < 2^-33: (line, token, value).
    let mut tiny: Vec<(usize, usize, f64, String)> = Vec::new();
    let mut vertex_lines: Vec<(usize, Vec<String>)> = Vec::new();
    for (idx, raw) in bytes.split(|&b| b == b'\n').enumerate() {
        let lineno = idx + 1;
        let line = std::str::from_utf8(raw).map_err(|_| parse_err(path, lineno, "line is not valid UTF-8"))?;
        let line = line.trim();
        let mut words = line.split_whitespace();
        match words.next() {
            None => {}
            Some(w) if w.starts_with('#') => {}
            Some("v") => {
                let vals: Vec<&str> = words.collect();
                if vals.len() < 3 {
                    return Err(parse_err(path, lineno, format!("vertex needs 3 coordinates, found {}", vals.len())));
                }
                for s in &vals[..3] {
                    let x: f64 =
                        s.parse().map_err(|_| parse_err(path, lineno, format!("invalid vertex coordinate `{s}`")))?;
                    if !x.is_finite() {
                        return Err(SceneError::NonFinite {
                            path: path.to_path_buf(),
                            line: lineno,
                            value: s.to_string(),
                        });
                    }
                    if x.abs() > MAX_COORD {
                        return Err(SceneError::OutOfRange {
                            path: path.to_path_buf(),
                            line: lineno,
                            value: s.to_string(),
                        });
                    }
                    max_abs = max_abs.max(x.abs());
                }
                let first_tiny = tiny.len();
                for (k, s) in vals[..3].iter().enumerate() {
                    let x: f64 = s.parse().expect("parsed above");
                    if !coordinate_ok(x) {
                        tiny.push((lineno, k, x, s.to_string()));
                    }
                }
                if tiny.len() > first_tiny {
                    vertex_lines.push((lineno, vals.iter().map(|v| v.to_string()).collect()));
                }
                nverts += 1;
            }
            Some(kw @ ("f" | "l")) => {
                let toks: Vec<&str> = words.collect();
                let min = if kw == "f" { 3 } else { 2 };
                if toks.len() < min {
                    return Err(parse_err(
                        path,
                        lineno,
                        format!("`{kw}` needs at least {min} vertices, found {}", toks.len()),
                    ));
                }
                for t in &toks {
                    // v, v/vt, v//vn, v/vt/vn: every index given must exist
                    // (tobj would overflow on a relative one that does not).
                    for (k, part) in t.split('/').enumerate().take(3) {
                        if k > 0 && part.is_empty() {
                            continue;
                        }
                        let (what, defined) = [("vertex", nverts), ("texture", ntex), ("normal", nnorm)][k];
                        let i: i64 = part
                            .parse()
                            .map_err(|_| parse_err(path, lineno, format!("invalid {what} index `{part}`")))?;
                        let ok = if i > 0 { i <= defined } else { i < 0 && -i <= defined };
                        if !ok {
                            return Err(parse_err(
                                path,
                                lineno,
                                format!("{what} index {i} out of range ({defined} defined so far)"),
                            ));
                        }
                    }
                }
                faces_in_model += 1;
                light_in_model = cur_o.as_deref().is_some_and(|n| names.matches(n))
                    || cur_g.as_deref().is_some_and(|n| names.matches(n));
            }
            Some(kw @ ("o" | "g")) => {
                if faces_in_model > 0 {
                    model_is_light.push(light_in_model);
                    faces_in_model = 0;
                }
                let name = line[1..].trim().to_string();
                if !name_lines.iter().any(|(n, _)| *n == name) {
                    name_lines.push((name.clone(), lineno));
                }
                if name.is_empty() && !ignored.iter().any(|(k, _)| k == kw) {
                    ignored.push((format!("{kw} (without a name)"), lineno));
                }
                if kw == "o" {
                    cur_o = Some(name);
                    cur_g = None;
                } else {
                    cur_g = Some(name);
                }
            }
            Some("usemtl" | "mtllib") if words.next().is_none() => blank.push(lineno),
            Some("vt") => ntex += 1,
            Some("vn") => nnorm += 1,
            Some("usemtl" | "mtllib" | "p") => {}
            Some(kw) if !ignored.iter().any(|(k, _)| k == kw) => ignored.push((kw.to_string(), lineno)),
            Some(_) => {}
        }
    }
    model_is_light.push(light_in_model && faces_in_model > 0);
    // A coordinate below 2^-33 (where the exact predicates end) is float noise
    // when it is also below 1e-9 of the largest: set to 0, and reported.
    // Otherwise the scene's scale itself is out of range: an error.
    let mut rewrite = Vec::new();
    let mut snapped = None;
    if let Some(&(line, _, _, ref v)) = tiny.iter().find(|t| t.2.abs() > 1e-9 * max_abs) {
        return Err(SceneError::OutOfRange { path: path.to_path_buf(), line, value: v.clone() });
    }
    if let Some((line, _, _, v)) = tiny.first() {
        snapped = Some((tiny.len(), *line, v.clone()));
        for (lineno, mut vals) in vertex_lines {
            for t in tiny.iter().filter(|t| t.0 == lineno) {
                vals[t.1] = "0".into();
            }
            rewrite.push((lineno, format!("v {}", vals.join(" "))));
        }
    }
    Ok(Prescan { model_is_light, name_lines, blank, rewrite, snapped, ignored })
}

/// Reads an OBJ file into triangles (vertex positions are f64 as written).
/// Faces under an `o` or `g` whose name `names` selects are light triangles.
pub fn read_obj(path: &Path, names: &LightNames) -> Result<ObjMesh, SceneError> {
    let bytes = std::fs::read(path).map_err(|source| SceneError::Io { path: path.to_path_buf(), source })?;
    parse_obj(path, &bytes, names)
}

/// Parses OBJ bytes; `path` is only used in messages.
pub fn parse_obj(path: &Path, bytes: &[u8], names: &LightNames) -> Result<ObjMesh, SceneError> {
    // A UTF-8 byte-order mark (written by some Windows tools) is not part of
    // the first statement.
    let bytes = bytes.strip_prefix(b"\xEF\xBB\xBF").unwrap_or(bytes);
    let scan = prescan(path, bytes, names)?;
    // Blank the lines tobj would reject for no geometric reason (line count kept).
    let cleaned: Vec<u8>;
    let bytes = if scan.blank.is_empty() && scan.rewrite.is_empty() {
        bytes
    } else {
        let mut out = Vec::with_capacity(bytes.len());
        for (idx, line) in bytes.split(|&b| b == b'\n').enumerate() {
            if idx > 0 {
                out.push(b'\n');
            }
            if scan.blank.binary_search(&(idx + 1)).is_ok() {
                out.push(b'#');
            } else if let Ok(k) = scan.rewrite.binary_search_by_key(&(idx + 1), |r| r.0) {
                out.extend_from_slice(scan.rewrite[k].1.as_bytes());
            } else {
                out.extend_from_slice(line);
            }
        }
        cleaned = out;
        &cleaned[..]
    };
    // Polygons come whole (`face_arities`) and are triangulated here, by ear
    // clipping in their plane: tobj's fan would give zero-area triangles at a
    // vertex lying on a side (a T-junction vertex), and dropping them opens
    // cracks that count as silhouettes.
    let opts = tobj::LoadOptions { triangulate: false, single_index: true, ignore_points: true, ignore_lines: true };
    let mut reader = std::io::Cursor::new(bytes);
    // Material libraries are looked up beside the OBJ file; a missing or
    // unreadable one only means no emissive faces.
    let dir = path.parent().unwrap_or(Path::new(".")).to_path_buf();
    let (models, materials) = tobj::load_obj_buf(&mut reader, &opts, |p| tobj::load_mtl(dir.join(p)))
        .map_err(|e| parse_err(path, 0, format!("OBJ parse error: {e}")))?;
    let materials = materials.unwrap_or_default();
    let emission = |id: Option<usize>| -> Option<f64> {
        let ke = materials.get(id?)?.emissive?;
        let r = (ke[0] + ke[1] + ke[2]) / 3.0;
        (r.is_finite() && r > 0.0).then_some(r)
    };
    let by_index = models.len() == scan.model_is_light.len();
    let mut mesh = ObjMesh::default();
    for &l in &scan.blank {
        mesh.warnings.push(format!("line {l}: ignored a `usemtl` or `mtllib` line without a name"));
    }
    for (kw, l) in &scan.ignored {
        mesh.warnings.push(format!("line {l}: ignored `{kw}` statements (first of them here)"));
    }
    if let Some((n, line, v)) = &scan.snapped {
        mesh.warnings.push(format!(
            "set {n} coordinate(s) below 2^-33 and below 1e-9 of the largest to 0 (the first on line {line}: {v})"
        ));
    }
    for (mi, m) in models.iter().enumerate() {
        let is_light = if by_index { scan.model_is_light[mi] } else { names.matches(&m.name) };
        let emits = emission(m.mesh.material_id);
        let model = match mesh.model_names.iter().position(|n| *n == m.name) {
            Some(k) => k as u32,
            None => {
                mesh.model_names.push(m.name.clone());
                mesh.model_lines.push(scan.name_lines.iter().find(|(n, _)| *n == m.name).map_or(0, |e| e.1));
                (mesh.model_names.len() - 1) as u32
            }
        };
        let pos = &m.mesh.positions;
        let p = |i: u32| -> Option<DVec3> {
            let i = i as usize * 3;
            Some(DVec3::new(*pos.get(i)?, *pos.get(i + 1)?, *pos.get(i + 2)?))
        };
        let ids = &m.mesh.indices;
        let arities: Vec<usize> = if m.mesh.face_arities.is_empty() {
            vec![3; ids.len() / 3]
        } else {
            m.mesh.face_arities.iter().map(|&a| a as usize).collect()
        };
        let mut tris: Vec<[u32; 3]> = Vec::with_capacity(ids.len());
        let mut start = 0;
        for a in arities {
            let poly = &ids[start..(start + a).min(ids.len())];
            start += a;
            if poly.len() < 3 {
                continue;
            }
            let pts: Option<Vec<DVec3>> = poly.iter().map(|&i| p(i)).collect();
            let pts = pts.ok_or_else(|| parse_err(path, 0, "face refers to a missing vertex"))?;
            tris.extend(triangulate_polygon(&pts).into_iter().map(|t| t.map(|k| poly[k])));
        }
        for t in tris {
            let tri = match (p(t[0]), p(t[1]), p(t[2])) {
                (Some(a), Some(b), Some(c)) => [a, b, c],
                _ => return Err(parse_err(path, 0, "face refers to a missing vertex")),
            };
            if is_light {
                mesh.light_triangles.push(tri);
                mesh.light_model.push(model);
                mesh.light_emission.push(emits);
            } else {
                mesh.triangles.push(tri);
                mesh.file_index.push(mesh.faces as u32);
                mesh.emission.push(emits);
                mesh.model.push(model);
            }
            mesh.faces += 1;
        }
    }
    Ok(mesh)
}

/// Triangles (indices into `pts`) of a polygon: the fan from its first
/// vertex when the polygon is convex and no fan triangle is flat, else ear
/// clipping in its plane with exact orientations: an ear is a strictly convex corner whose
/// triangle holds no other vertex, not even on its sides, so a vertex lying
/// on a side of the polygon stays a vertex of the triangles beside it and no
/// triangle has zero area. A polygon that has no ear at some step (self-
/// intersecting, or not planar enough to project) is fanned from its first
/// vertex, as tobj would.
fn triangulate_polygon(pts: &[DVec3]) -> Vec<[usize; 3]> {
    let n = pts.len();
    if n == 3 {
        return vec![[0, 1, 2]];
    }
    let fan = || (1..n - 1).map(|i| [0, i, i + 1]).collect::<Vec<_>>();
    // Newell's normal; project by dropping its largest axis, keeping the
    // polygon's turning counter-clockwise.
    let mut nrm = DVec3::ZERO;
    for i in 0..n {
        let (a, b) = (pts[i], pts[(i + 1) % n]);
        nrm += DVec3::new((a.y - b.y) * (a.z + b.z), (a.z - b.z) * (a.x + b.x), (a.x - b.x) * (a.y + b.y));
    }
    let axis = if nrm.x.abs() >= nrm.y.abs() && nrm.x.abs() >= nrm.z.abs() {
        0
    } else if nrm.y.abs() >= nrm.z.abs() {
        1
    } else {
        2
    };
    let (u, v) = ((axis + 1) % 3, (axis + 2) % 3);
    if nrm[axis] == 0.0 {
        return fan();
    }
    let flip = nrm[axis] < 0.0;
    let q: Vec<robust::Coord<f64>> = pts
        .iter()
        .map(|p| {
            let (x, y) = (p[u], p[v]);
            if flip { robust::Coord { x: y, y: x } } else { robust::Coord { x, y } }
        })
        .collect();
    let orient = |a: usize, b: usize, c: usize| robust::orient2d(q[a], q[b], q[c]);
    let same = |a: usize, b: usize| q[a].x == q[b].x && q[a].y == q[b].y;
    // A convex polygon whose fan from its first vertex has no flat triangle
    // keeps that fan (tobj's triangulation, and so the same triangles as
    // before for every ordinary quad).
    let convex = (0..n).all(|i| orient((i + n - 1) % n, i, (i + 1) % n) >= 0.0);
    if convex && (1..n - 1).all(|i| orient(0, i, i + 1) > 0.0) {
        return fan();
    }
    let mut ring: Vec<usize> = (0..n).collect();
    let mut out = Vec::with_capacity(n - 2);
    while ring.len() > 3 {
        let m = ring.len();
        let ear = (0..m).find(|&i| {
            let (a, b, c) = (ring[(i + m - 1) % m], ring[i], ring[(i + 1) % m]);
            if orient(a, b, c) <= 0.0 {
                return false;
            }
            !ring.iter().any(|&w| {
                w != a
                    && w != b
                    && w != c
                    && !same(w, a)
                    && !same(w, b)
                    && !same(w, c)
                    && orient(a, b, w) >= 0.0
                    && orient(b, c, w) >= 0.0
                    && orient(c, a, w) >= 0.0
            })
        });
        let Some(i) = ear else { return fan() };
        out.push([ring[(i + m - 1) % m], ring[i], ring[(i + 1) % m]]);
        ring.remove(i);
    }
    if orient(ring[0], ring[1], ring[2]) > 0.0 {
        out.push([ring[0], ring[1], ring[2]]);
    } else if out.is_empty() {
        return fan();
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(s: &str) -> Result<ObjMesh, SceneError> {
        parse_obj(Path::new("t.obj"), s.as_bytes(), &LightNames::Prefix("light".into()))
    }

    #[test]
    fn light_group_under_object_is_found() {
        let m = parse("v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\no light\ng lamp\nf 1 3 2\no room\nf 1 2 4\n").unwrap();
        assert_eq!(m.light_triangles.len(), 1);
        assert_eq!(m.triangles.len(), 1);
    }

    #[test]
    fn errors_name_the_line() {
        let e = parse("v 0 0 0\nv 1 0\n").unwrap_err();
        assert!(matches!(e, SceneError::ObjParse { line: 2, .. }), "{e}");
        let e = parse("v 0 0 0\nv nan 0 0\n").unwrap_err();
        assert!(matches!(e, SceneError::NonFinite { line: 2, .. }), "{e}");
        let e = parse("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 4\n").unwrap_err();
        assert!(matches!(e, SceneError::ObjParse { line: 4, .. }), "{e}");
        let e = parse("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 -4\n").unwrap_err();
        assert!(matches!(e, SceneError::ObjParse { line: 4, .. }), "{e}");
        let e = parse("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 99999999999999999999999\n").unwrap_err();
        assert!(matches!(e, SceneError::ObjParse { line: 4, .. }), "{e}");
        let e = parse("v 1e300 0 0\n").unwrap_err();
        assert!(matches!(e, SceneError::OutOfRange { line: 1, .. }), "{e}");
    }

    #[test]
    fn negative_indices_resolve() {
        let m = parse("v 0 0 0\nv 1 0 0\nv 0 1 0\nf -3 -2 -1\n").unwrap();
        assert_eq!(m.triangles.len(), 1);
    }
}
