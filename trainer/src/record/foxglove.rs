//! Foxglove's scene messages (`foxglove.SceneUpdate` and what it holds), as
//! types: every field Foxglove's JSON schema requires is present, so its
//! 3D panel draws the arena as recorded. The field names are Foxglove's.

use serde::Serialize;

/// A message's time: whole seconds and nanoseconds.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Time {
    /// Whole seconds.
    pub sec: u64,
    /// Nanoseconds past `sec`.
    pub nsec: u64,
}

impl Time {
    /// The time `ns` nanoseconds from zero.
    #[must_use]
    pub fn from_nanos(ns: u64) -> Self {
        Self {
            sec: ns / 1_000_000_000,
            nsec: ns % 1_000_000_000,
        }
    }
}

/// A point or size in the arena's frame.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Vector3 {
    /// x.
    pub x: f64,
    /// y.
    pub y: f64,
    /// z.
    pub z: f64,
}

/// An orientation.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Quaternion {
    /// x.
    pub x: f64,
    /// y.
    pub y: f64,
    /// z.
    pub z: f64,
    /// w.
    pub w: f64,
}

/// A position with an orientation.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Pose {
    /// Where.
    pub position: Vector3,
    /// Which way.
    pub orientation: Quaternion,
}

/// A colour, each channel in [0, 1].
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Color {
    /// Red.
    pub r: f64,
    /// Green.
    pub g: f64,
    /// Blue.
    pub b: f64,
    /// Opacity.
    pub a: f64,
}

/// A sphere (Corral's agents).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SpherePrimitive {
    /// Centre.
    pub pose: Pose,
    /// Diameters along the axes.
    pub size: Vector3,
    /// Colour.
    pub color: Color,
}

/// A cylinder along z (round obstacles, capture discs).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct CylinderPrimitive {
    /// Centre.
    pub pose: Pose,
    /// Diameters and height.
    pub size: Vector3,
    /// Radius factor at the bottom.
    pub bottom_scale: f64,
    /// Radius factor at the top.
    pub top_scale: f64,
    /// Colour.
    pub color: Color,
}

/// A line through points; `type` 0 is a strip, 2 a closed loop.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct LinePrimitive {
    /// 0 strip, 1 separate segments, 2 loop.
    #[serde(rename = "type")]
    pub kind: u8,
    /// Frame of the points.
    pub pose: Pose,
    /// Width.
    pub thickness: f64,
    /// Whether `thickness` is in pixels.
    pub scale_invariant: bool,
    /// The points.
    pub points: Vec<Vector3>,
    /// One colour for the whole line.
    pub color: Color,
    /// Per-point colours (none here).
    pub colors: Vec<Color>,
    /// Point order (none: as listed).
    pub indices: Vec<u32>,
}

/// Filled triangles (polygon obstacles).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct TrianglePrimitive {
    /// Frame of the points.
    pub pose: Pose,
    /// Three points per triangle.
    pub points: Vec<Vector3>,
    /// One colour for all.
    pub color: Color,
    /// Per-point colours (none here).
    pub colors: Vec<Color>,
    /// Point order (none: as listed).
    pub indices: Vec<u32>,
}

/// A label.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct TextPrimitive {
    /// Where.
    pub pose: Pose,
    /// Whether it always faces the camera.
    pub billboard: bool,
    /// Size.
    pub font_size: f64,
    /// Whether `font_size` is in pixels.
    pub scale_invariant: bool,
    /// Colour.
    pub color: Color,
    /// The text.
    pub text: String,
}

/// A key and value attached to an entity.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct KeyValuePair {
    /// Key.
    pub key: String,
    /// Value.
    pub value: String,
}

/// Kinds of primitive Corral never draws: always an empty list.
pub type Unused = [(); 0];

/// One thing in the scene (the arena, a pursuer, an evader) with its parts.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SceneEntity {
    /// When.
    pub timestamp: Time,
    /// The frame it is drawn in.
    pub frame_id: String,
    /// Its id: a message replaces the entity of the same id.
    pub id: String,
    /// How long it shows (zero: until replaced).
    pub lifetime: Time,
    /// Whether it moves with its frame.
    pub frame_locked: bool,
    /// Extra data (none here).
    pub metadata: Vec<KeyValuePair>,
    /// Arrows.
    pub arrows: Unused,
    /// Cubes.
    pub cubes: Unused,
    /// Spheres.
    pub spheres: Vec<SpherePrimitive>,
    /// Cylinders.
    pub cylinders: Vec<CylinderPrimitive>,
    /// Lines.
    pub lines: Vec<LinePrimitive>,
    /// Triangles.
    pub triangles: Vec<TrianglePrimitive>,
    /// Labels.
    pub texts: Vec<TextPrimitive>,
    /// Meshes.
    pub models: Unused,
}

impl SceneEntity {
    /// An entity of the arena frame with no parts yet.
    #[must_use]
    pub fn new(time: Time, id: String) -> Self {
        Self {
            timestamp: time,
            frame_id: "arena".into(),
            id,
            lifetime: Time { sec: 0, nsec: 0 },
            frame_locked: false,
            metadata: Vec::new(),
            arrows: [],
            cubes: [],
            spheres: Vec::new(),
            cylinders: Vec::new(),
            lines: Vec::new(),
            triangles: Vec::new(),
            texts: Vec::new(),
            models: [],
        }
    }
}

/// Removes entities: `type` 0 the one of `id`, 1 all of them.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SceneEntityDeletion {
    /// When.
    pub timestamp: Time,
    /// 0 by id, 1 all.
    #[serde(rename = "type")]
    pub kind: u8,
    /// The entity, for `type` 0.
    pub id: String,
}

/// What changes in the scene at one time.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SceneUpdate {
    /// Entities removed first.
    pub deletions: Vec<SceneEntityDeletion>,
    /// Entities added or replaced.
    pub entities: Vec<SceneEntity>,
}
