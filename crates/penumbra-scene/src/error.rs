//! The loader's error type.

use std::path::PathBuf;

/// Everything that can go wrong when loading a scene. Every variant names the
/// file, and where it can, the line and the offending value.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum SceneError {
    /// The file could not be read.
    #[error("{path}: cannot read: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
    /// A malformed line in an OBJ file.
    #[error("{path}:{line}: {message}")]
    ObjParse {
        /// The file.
        path: PathBuf,
        /// 1-based line number (0 when tobj reported an error without one).
        line: usize,
        /// What is wrong.
        message: String,
    },
    /// A coordinate that is NaN or infinite.
    #[error("{path}:{line}: non-finite coordinate `{value}`")]
    NonFinite {
        /// The file.
        path: PathBuf,
        /// 1-based line number (0 for coordinates not from a file).
        line: usize,
        /// The value as written.
        value: String,
    },
    /// A coordinate outside the range in which the predicates are exact.
    #[error(
        "{path}:{line}: coordinate `{value}` is outside the supported range (0 or 2^-33 <= |x| <= 2^64), where exact predicates cannot be guaranteed"
    )]
    OutOfRange {
        /// The file.
        path: PathBuf,
        /// 1-based line number (0 for coordinates not from a file).
        line: usize,
        /// The value as written.
        value: String,
    },
    /// A malformed scene manifest.
    #[error("{path}: {message}")]
    Manifest {
        /// The file.
        path: PathBuf,
        /// What is wrong (with line and column where the TOML parser gave them).
        message: String,
    },
    /// No light was given or found.
    #[error("{path}: no light: {message}")]
    NoLight {
        /// The file.
        path: PathBuf,
        /// Where the light was looked for.
        message: String,
    },
    /// A light is unusable.
    #[error("{path}: {light}: {source}")]
    Light {
        /// The file that defined the light.
        path: PathBuf,
        /// Which light: its object and line, or its place in the manifest.
        light: String,
        /// Why.
        source: LightError,
    },
    /// No usable triangle is left.
    #[error("{path}: empty scene: {message}")]
    EmptyScene {
        /// The file.
        path: PathBuf,
        /// Detail (for example, how many triangles were dropped).
        message: String,
    },
    /// The file type is not supported.
    #[error("{path}: unsupported scene file (expected a .toml manifest or an .obj file)")]
    UnsupportedFile {
        /// The file.
        path: PathBuf,
    },
}

/// Why a light polygon is rejected.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum LightError {
    /// A radiance that is not a finite positive number.
    #[error("the light's radiance must be a finite positive number, got {value}")]
    Radiance {
        /// The value given.
        value: String,
    },
    /// No vertices.
    #[error("the light has no vertices")]
    Empty,
    /// A non-finite vertex.
    #[error("light vertex {index} is not finite: {value}")]
    NonFinite {
        /// Index of the vertex as given.
        index: usize,
        /// Its coordinates.
        value: String,
    },
    /// Zero length or zero area.
    #[error("the light is degenerate: {reason}")]
    Degenerate {
        /// Why.
        reason: String,
    },
    /// A vertex farther from the light's best-fit plane than the tolerance
    /// (with tolerance 0: any vertex off the plane of the first three).
    #[error(
        "the light is not planar: vertex {index} {value} is {distance:.3e} off the plane of the others, more than the tolerance {tolerance:.3e} (`light_plane_tolerance` × the light's size)"
    )]
    NotPlanar {
        /// Index of the vertex (after dropping collinear ones).
        index: usize,
        /// Its coordinates.
        value: String,
        /// Its distance from the best-fit plane.
        distance: f64,
        /// The absolute tolerance.
        tolerance: f64,
    },
    /// A light within the tolerance of its plane that cannot be moved onto an
    /// exactly representable plane within the tolerance (a light tiny for its
    /// distance from the origin).
    #[error(
        "the light cannot be made exactly planar within the tolerance: its vertices would move by {moved:.3e}, more than {tolerance:.3e}"
    )]
    Unprojectable {
        /// How far the vertices would move.
        moved: f64,
        /// The absolute tolerance.
        tolerance: f64,
    },
    /// A light plane tolerance that is not a finite non-negative number.
    #[error("`light_plane_tolerance` must be a finite non-negative number, got {value}")]
    Tolerance {
        /// The value given.
        value: String,
    },
    /// A reflex or self-intersecting polygon.
    #[error("the light is not strictly convex: {reason}")]
    NotConvex {
        /// Why.
        reason: String,
    },
    /// A scene triangle passes through the open light polygon (crosses its
    /// plane inside it), so part of the light is cut off by geometry.
    #[error("scene triangle {face} ({vertices}) passes through the light polygon")]
    Pierced {
        /// Index of the triangle among the kept scene triangles.
        face: usize,
        /// Its vertices.
        vertices: String,
    },
}
