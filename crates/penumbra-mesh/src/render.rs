//! Pictures of a lit mesh: a small z-buffered rasteriser with perspective-
//! correct Gouraud interpolation of the vertex irradiance, back-face culling
//! (so a camera outside a room sees into it through the walls that face
//! away), clipping at a near plane, and the curves drawn over the surfaces
//! in a colour per class.
//!
//! Grey level = the tone-mapped irradiance ([`ToneMap`]), plus a small
//! ambient term (8 % of white, by the angle to the view) so that surfaces in
//! umbra keep their shape; the irradiance itself is never changed.

use crate::Mesh;
use crate::io::ToneMap;
use crate::shade::Lighting;
use glam::DVec3;
use penumbra_scene::{Camera, EventClass, Scene};

/// A perspective camera.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct View {
    /// Eye position.
    pub eye: DVec3,
    /// The point looked at.
    pub target: DVec3,
    /// The up direction.
    pub up: DVec3,
    /// Vertical field of view in degrees.
    pub fov_deg: f64,
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
}

impl View {
    /// The manifest's camera.
    pub fn from_camera(c: &Camera) -> View {
        View {
            eye: DVec3::from_array(c.eye),
            target: DVec3::from_array(c.target),
            up: DVec3::from_array(c.up),
            fov_deg: c.fov_deg,
            width: c.width,
            height: c.height,
        }
    }

    /// A camera framing the whole scene from above and to one side: up is
    /// the axis nearest the direction a polygon light emits away from (+y
    /// for other lights), and the eye looks down at 35° from outside the
    /// scene's bounding sphere.
    pub fn auto(scene: &Scene, width: u32, height: u32) -> View {
        let (lo, hi) = scene.bounds();
        let c = 0.5 * (lo + hi);
        let radius = 0.5 * (hi - lo).length();
        let mut up = DVec3::Y;
        if let [a, b, c, ..] = scene.light.vertices() {
            let n = (*b - *a).cross(*c - *a);
            let k = n.abs().max_position();
            up = DVec3::ZERO;
            up[k] = -n[k].signum();
        }
        let (h1, h2) = up.any_orthonormal_pair();
        let dir = (0.75 * h1 + 0.6 * h2).normalize() * 35f64.to_radians().cos() + up * 35f64.to_radians().sin();
        let fov = 45.0f64;
        let dist = radius / (0.5 * fov.to_radians()).sin() * 1.02;
        View { eye: c + dir * dist, target: c, up, fov_deg: fov, width, height }
    }
}

/// Per scene face: whether the view may see it — its front faces the eye and
/// it is not wholly outside one side of the view frustum. Conservative: a
/// face hidden behind others counts as seen (no occlusion test), so
/// `--receivers visible` gives every curve the picture can show, and some it
/// cannot.
pub fn visible_faces(scene: &Scene, view: &View) -> Vec<bool> {
    let f = (view.target - view.eye).normalize();
    let r = f.cross(view.up).normalize();
    let u = r.cross(f);
    let tv = (0.5 * view.fov_deg.to_radians()).tan();
    let th = tv * view.width as f64 / view.height.max(1) as f64;
    // Inward normals through the eye: in front, and within each side.
    let sides = [f, th * f - r, th * f + r, tv * f - u, tv * f + u];
    (0..scene.triangles.len() as u32)
        .map(|k| {
            let t = scene.triangle(k);
            let front = (t[1] - t[0]).cross(t[2] - t[0]).dot(view.eye - t[0]) > 0.0;
            front && sides.iter().all(|n| t.iter().any(|p| n.dot(*p - view.eye) >= 0.0))
        })
        .collect()
}

/// The colour of a class's curves.
pub fn class_colour(c: EventClass) -> [u8; 3] {
    match c {
        EventClass::Ve => [230, 40, 40],
        EventClass::Ev => [40, 200, 60],
        EventClass::Eee => [50, 110, 255],
        EventClass::Evn => [255, 160, 20],
        EventClass::Eeen => [220, 60, 220],
    }
}

struct Camera3 {
    eye: DVec3,
    r: DVec3,
    u: DVec3,
    f: DVec3,
    focal: f64,
    w: f64,
    h: f64,
    near: f64,
}

impl Camera3 {
    fn new(v: &View, near: f64) -> Camera3 {
        let f = (v.target - v.eye).normalize();
        let r = f.cross(v.up).normalize();
        let u = r.cross(f);
        let focal = 0.5 * v.height as f64 / (0.5 * v.fov_deg.to_radians()).tan();
        Camera3 { eye: v.eye, r, u, f, focal, w: v.width as f64, h: v.height as f64, near }
    }
    /// Camera-space coordinates (x right, y up, z depth).
    fn cam(&self, p: DVec3) -> DVec3 {
        let d = p - self.eye;
        DVec3::new(d.dot(self.r), d.dot(self.u), d.dot(self.f))
    }
    /// Screen position and 1/depth of a camera-space point in front.
    fn screen(&self, c: DVec3) -> [f64; 3] {
        [0.5 * self.w + self.focal * c.x / c.z, 0.5 * self.h - self.focal * c.y / c.z, 1.0 / c.z]
    }
}

/// Clips a camera-space polygon (with one attribute per vertex) to `z ≥ near`.
fn clip_near(poly: &[(DVec3, f64)], near: f64) -> Vec<(DVec3, f64)> {
    let mut out = Vec::with_capacity(poly.len() + 2);
    for i in 0..poly.len() {
        let (a, b) = (poly[i], poly[(i + 1) % poly.len()]);
        let (ia, ib) = (a.0.z >= near, b.0.z >= near);
        if ia {
            out.push(a);
        }
        if ia != ib {
            let t = (near - a.0.z) / (b.0.z - a.0.z);
            out.push((a.0 + (b.0 - a.0) * t, a.1 + (b.1 - a.1) * t));
        }
    }
    out
}

/// Renders `mesh` lit by `lit` (unlit: every vertex at the ambient level)
/// seen through `view`; with `curves`, its curve edges drawn on top where
/// they are not hidden.
pub fn render(mesh: &Mesh, lit: Option<&Lighting>, view: &View, curves: bool) -> image::RgbImage {
    let (w, h) = (view.width as usize, view.height as usize);
    let e: Vec<f64> = lit.map_or_else(|| vec![0.0; mesh.vertices.len()], |l| l.irradiance.clone());
    let tone = ToneMap::auto(&e);
    let extent = mesh.vertices.iter().fold(0.0f64, |m, p| m.max((*p - view.eye).length()));
    let cam = Camera3::new(view, 1e-4 * extent.max(1e-300));
    let mut depth = vec![0.0f64; w * h];
    let mut colour = vec![[28u8, 30, 36]; w * h];
    for (t, tri) in mesh.triangles.iter().enumerate() {
        let p = mesh.triangle(t);
        let n = (p[1] - p[0]).cross(p[2] - p[0]);
        if n.dot(p[0] - view.eye) >= 0.0 {
            continue;
        }
        let ambient = 0.08 * (n.normalize().dot((view.eye - p[0]).normalize())).abs();
        let poly: Vec<(DVec3, f64)> = (0..3).map(|k| (cam.cam(p[k]), tone.level(e[tri[k] as usize]))).collect();
        let poly = clip_near(&poly, cam.near);
        if poly.len() < 3 {
            continue;
        }
        let sp: Vec<([f64; 3], f64)> = poly.iter().map(|(c, g)| (cam.screen(*c), *g)).collect();
        for k in 1..sp.len() - 1 {
            raster_triangle([sp[0], sp[k], sp[k + 1]], ambient, w, h, &mut depth, &mut colour);
        }
    }
    if curves {
        for ce in &mesh.curve_edges {
            let [a, b] = ce.vertices.map(|i| cam.cam(mesh.vertices[i as usize]));
            let seg = clip_near(&[(a, 0.0), (b, 1.0)], cam.near);
            if seg.len() < 2 {
                continue;
            }
            let rgb = class_colour(mesh.curves[ce.curve as usize].class);
            draw_line(cam.screen(seg[0].0), cam.screen(seg[1].0), rgb, w, h, &depth, &mut colour);
        }
    }
    image::RgbImage::from_fn(view.width, view.height, |x, y| image::Rgb(colour[y as usize * w + x as usize]))
}

fn raster_triangle(
    v: [([f64; 3], f64); 3],
    ambient: f64,
    w: usize,
    h: usize,
    depth: &mut [f64],
    colour: &mut [[u8; 3]],
) {
    let [(a, ga), (b, gb), (c, gc)] = v;
    let area = (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]);
    if area == 0.0 || !area.is_finite() {
        return;
    }
    let xmin = a[0].min(b[0]).min(c[0]).floor().max(0.0) as usize;
    let xmax = (a[0].max(b[0]).max(c[0]).ceil() as isize).min(w as isize - 1);
    let ymin = a[1].min(b[1]).min(c[1]).floor().max(0.0) as usize;
    let ymax = (a[1].max(b[1]).max(c[1]).ceil() as isize).min(h as isize - 1);
    if xmax < 0 || ymax < 0 {
        return;
    }
    for y in ymin..=ymax as usize {
        for x in xmin..=xmax as usize {
            let (px, py) = (x as f64 + 0.5, y as f64 + 0.5);
            let w0 = ((b[0] - px) * (c[1] - py) - (b[1] - py) * (c[0] - px)) / area;
            let w1 = ((c[0] - px) * (a[1] - py) - (c[1] - py) * (a[0] - px)) / area;
            let w2 = 1.0 - w0 - w1;
            if w0 < 0.0 || w1 < 0.0 || w2 < 0.0 {
                continue;
            }
            let iz = w0 * a[2] + w1 * b[2] + w2 * c[2];
            let k = y * w + x;
            if iz <= depth[k] {
                continue;
            }
            depth[k] = iz;
            // Perspective-correct: the attribute over depth is affine on screen.
            let g = (w0 * ga * a[2] + w1 * gb * b[2] + w2 * gc * c[2]) / iz;
            let level = (ambient + (1.0 - ambient) * g).clamp(0.0, 1.0);
            let byte = (level * 255.0).round() as u8;
            colour[k] = [byte, byte, byte];
        }
    }
}

fn draw_line(a: [f64; 3], b: [f64; 3], rgb: [u8; 3], w: usize, h: usize, depth: &[f64], colour: &mut [[u8; 3]]) {
    let steps = ((b[0] - a[0]).abs().max((b[1] - a[1]).abs()).ceil() as usize).clamp(1, 1 << 16);
    for s in 0..=steps {
        let t = s as f64 / steps as f64;
        let (x, y, iz) = (a[0] + (b[0] - a[0]) * t, a[1] + (b[1] - a[1]) * t, a[2] + (b[2] - a[2]) * t);
        if !(x >= 0.0 && y >= 0.0 && x < w as f64 && y < h as f64) {
            continue;
        }
        let k = y as usize * w + x as usize;
        // Drawn where the surface there is not clearly nearer than the curve.
        if iz >= depth[k] * (1.0 - 2e-3) {
            colour[k] = rgb;
        }
    }
}
