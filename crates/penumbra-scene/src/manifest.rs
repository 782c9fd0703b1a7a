//! Scene manifests (`scenes/NAME.toml`) and the options they carry.
//!
//! ```toml
//! obj = "cornell_box.obj"      # relative to the manifest
//! name = "cornell"             # optional; default: the manifest's file stem
//! classes = "auto"             # "auto" (default), "all", or a list: ["ve", "ev"]
//! receivers = "facing"         # "facing" (default) or "all"
//! weld = 1e-9                  # optional: merge vertices closer than weld × scene diagonal
//! light_plane_tolerance = 1e-5 # optional: how far (× the light's size) a light may be off planar
//!                              # and strictly convex; it is then fitted exactly (default 1e-5)
//! [light]                      # or several: [[light]] tables, one per light
//! object = "light"             # an OBJ `o`/`g` name ...
//! # vertices = [[x, y, z], …]  # ... or explicit vertices, counter-clockwise seen from the emitting side
//! radiance = 1.0               # optional; default: the MTL `Ke` mean of the light's faces, else 1
//! [camera]                     # optional: the camera of rendered pictures
//! eye = [0, 1, 5]
//! target = [0, 1, 0]
//! # up = [0, 1, 0], fov_deg = 50, width = 960, height = 720
//! ```

use serde::Deserialize;
use std::fmt;
use std::str::FromStr;

/// The five event classes of DESIGN §4.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum EventClass {
    /// Light vertex + scene edge.
    Ve,
    /// Light edge + scene vertex.
    Ev,
    /// Light edge + two scene edges.
    Eee,
    /// Scene vertex + scene edge, lines through the light.
    Evn,
    /// Three scene edges, lines through the light.
    Eeen,
}

impl EventClass {
    /// All classes in report order.
    pub const ALL: [EventClass; 5] =
        [EventClass::Ve, EventClass::Ev, EventClass::Eee, EventClass::Evn, EventClass::Eeen];

    /// The report name: `VE`, `EV`, `EEE`, `EVn`, `EEEn`.
    pub fn name(self) -> &'static str {
        match self {
            EventClass::Ve => "VE",
            EventClass::Ev => "EV",
            EventClass::Eee => "EEE",
            EventClass::Evn => "EVn",
            EventClass::Eeen => "EEEn",
        }
    }
}

impl fmt::Display for EventClass {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for EventClass {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s.to_ascii_lowercase().as_str() {
            "ve" => Ok(EventClass::Ve),
            "ev" => Ok(EventClass::Ev),
            "eee" => Ok(EventClass::Eee),
            "evn" => Ok(EventClass::Evn),
            "eeen" => Ok(EventClass::Eeen),
            _ => Err(format!("unknown event class `{s}` (expected ve, ev, eee, evn, eeen, all or auto)")),
        }
    }
}

/// Which classes to compute.
#[derive(Clone, Debug, PartialEq, Eq, Default)]
pub enum ClassSpec {
    /// Decide from the light and the scene (DESIGN §7).
    #[default]
    Auto,
    /// Exactly these (still narrowed to what the light can cast).
    List(Vec<EventClass>),
}

impl FromStr for ClassSpec {
    type Err = String;
    /// `auto`, `all`, or a comma-separated list such as `ve,ev`.
    fn from_str(s: &str) -> Result<Self, String> {
        match s.trim().to_ascii_lowercase().as_str() {
            "auto" => Ok(ClassSpec::Auto),
            "all" => Ok(ClassSpec::List(EventClass::ALL.to_vec())),
            list => {
                let mut v: Vec<EventClass> = Vec::new();
                for part in list.split(',') {
                    let c: EventClass = part.trim().parse()?;
                    if !v.contains(&c) {
                        v.push(c);
                    }
                }
                v.sort();
                Ok(ClassSpec::List(v))
            }
        }
    }
}

/// Which faces receive curves (DESIGN §7).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
#[non_exhaustive]
pub enum Receivers {
    /// Only faces whose front faces at least one light point.
    #[default]
    Facing,
    /// Every face.
    All,
    /// Faces facing a light point that the camera may see (see
    /// `Config::visible_faces`): the receivers of a picture.
    Visible,
}

impl Receivers {
    /// `facing`, `all` or `visible`.
    pub fn name(self) -> &'static str {
        match self {
            Receivers::Facing => "facing",
            Receivers::All => "all",
            Receivers::Visible => "visible",
        }
    }
}

impl FromStr for Receivers {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "facing" => Ok(Receivers::Facing),
            "all" => Ok(Receivers::All),
            "visible" => Ok(Receivers::Visible),
            _ => Err(format!("unknown receivers `{s}` (expected `facing`, `all` or `visible`)")),
        }
    }
}

#[derive(Deserialize, Debug)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawManifest {
    pub obj: String,
    pub name: Option<String>,
    pub light: Option<RawLights>,
    pub classes: Option<RawClasses>,
    pub receivers: Option<String>,
    pub weld: Option<f64>,
    pub light_plane_tolerance: Option<f64>,
    pub camera: Option<Camera>,
}

/// A camera for rendered pictures (`[camera]` in a manifest).
#[derive(Deserialize, Debug, Clone, Copy, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Camera {
    /// Eye position.
    pub eye: [f64; 3],
    /// The point looked at.
    pub target: [f64; 3],
    /// The up direction (default +y).
    #[serde(default = "Camera::default_up")]
    pub up: [f64; 3],
    /// Vertical field of view in degrees (default 50).
    #[serde(default = "Camera::default_fov")]
    pub fov_deg: f64,
    /// Picture width in pixels (default 960).
    #[serde(default = "Camera::default_width")]
    pub width: u32,
    /// Picture height in pixels (default 720).
    #[serde(default = "Camera::default_height")]
    pub height: u32,
}

impl Camera {
    fn default_up() -> [f64; 3] {
        [0.0, 1.0, 0.0]
    }
    fn default_fov() -> f64 {
        50.0
    }
    fn default_width() -> u32 {
        960
    }
    fn default_height() -> u32 {
        720
    }

    /// Checks the values: finite, eye ≠ target, up not along the view, the
    /// field of view in (0°, 180°), a picture of 1 … 16384 pixels a side.
    pub fn check(&self) -> Result<(), String> {
        let all = self.eye.iter().chain(&self.target).chain(&self.up).chain(std::iter::once(&self.fov_deg));
        if let Some(x) = all.into_iter().find(|x| !x.is_finite()) {
            return Err(format!("`camera` values must be finite, got {x}"));
        }
        let d: Vec<f64> = (0..3).map(|i| self.target[i] - self.eye[i]).collect();
        let cross = [
            d[1] * self.up[2] - d[2] * self.up[1],
            d[2] * self.up[0] - d[0] * self.up[2],
            d[0] * self.up[1] - d[1] * self.up[0],
        ];
        if d.iter().all(|x| *x == 0.0) {
            return Err("`camera.eye` and `camera.target` coincide".into());
        }
        if cross.iter().all(|x| *x == 0.0) {
            return Err("`camera.up` is parallel to the view direction".into());
        }
        if !(self.fov_deg > 0.0 && self.fov_deg < 180.0) {
            return Err(format!("`camera.fov_deg` must be in (0, 180), got {}", self.fov_deg));
        }
        for (name, v) in [("width", self.width), ("height", self.height)] {
            if !(1..=16384).contains(&v) {
                return Err(format!("`camera.{name}` must be in 1 … 16384, got {v}"));
            }
        }
        Ok(())
    }
}

/// `[light]` (one table) or `[[light]]` (an array of them).
#[derive(Deserialize, Debug)]
#[serde(untagged)]
pub(crate) enum RawLights {
    One(RawLight),
    Many(Vec<RawLight>),
}

impl RawManifest {
    /// The manifest's lights, in order (none: the OBJ's own).
    pub fn lights(&self) -> &[RawLight] {
        match &self.light {
            None => &[],
            Some(RawLights::One(l)) => std::slice::from_ref(l),
            Some(RawLights::Many(v)) => v,
        }
    }
}

#[derive(Deserialize, Debug)]
#[serde(untagged)]
pub(crate) enum RawClasses {
    One(String),
    Many(Vec<String>),
}

#[derive(Deserialize, Debug)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawLight {
    pub object: Option<String>,
    pub vertices: Option<Vec<[f64; 3]>>,
    pub radiance: Option<f64>,
}

impl RawClasses {
    pub fn parse(&self) -> Result<ClassSpec, String> {
        match self {
            RawClasses::One(s) => s.parse(),
            RawClasses::Many(v) => v.join(",").parse(),
        }
    }
}
