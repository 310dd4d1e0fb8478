//! The `/scene` topic: the arena drawn top-down for Foxglove's 3D panel
//! (walls, obstacles, pursuers with their capture discs, evaders, trails),
//! and its schema.

use super::episode::{EpisodeLog, Frame, TRAIL};
use super::foxglove::{
    Color, CylinderPrimitive, LinePrimitive, Pose, Quaternion, SceneEntity, SceneEntityDeletion,
    SceneUpdate, SpherePrimitive, TextPrimitive, Time, TrianglePrimitive, Vector3,
};
use super::messages::q;
use super::messages::{array, int, num, nums, object};
use corral_core::{Obstacle, Scenario, Vec2};
use serde_json::{Value, json};

// The scene: the arena, then each agent with its trail and label.

const WALL: Color = rgba(0.85, 0.85, 0.85, 1.0);
const OBSTACLE: Color = rgba(0.45, 0.45, 0.5, 0.9);
const PURSUER: Color = rgba(0.12, 0.47, 0.71, 1.0);
const CAPTURE: Color = rgba(0.12, 0.47, 0.71, 0.2);
const EVADER: Color = rgba(0.84, 0.15, 0.16, 1.0);
const CAUGHT: Color = rgba(0.6, 0.6, 0.6, 1.0);

const fn rgba(r: f64, g: f64, b: f64, a: f64) -> Color {
    Color { r, g, b, a }
}

fn point(p: Vec2) -> Vector3 {
    Vector3 {
        x: q(p.x),
        y: q(p.y),
        z: 0.0,
    }
}

fn pose(p: Vec2) -> Pose {
    Pose {
        position: point(p),
        orientation: Quaternion {
            x: 0.0,
            y: 0.0,
            z: 0.0,
            w: 1.0,
        },
    }
}

/// `kind`: 0 line strip, 2 line loop.
fn line(kind: u8, points: &[Vec2], thickness: f64, color: Color) -> LinePrimitive {
    LinePrimitive {
        kind,
        pose: pose(Vec2::ZERO),
        thickness,
        scale_invariant: false,
        points: points.iter().map(|p| point(*p)).collect(),
        color,
        colors: Vec::new(),
        indices: Vec::new(),
    }
}

fn text(p: Vec2, text: String) -> TextPrimitive {
    TextPrimitive {
        pose: pose(p + Vec2::new(0.0, 0.06)),
        billboard: true,
        font_size: 14.0,
        scale_invariant: true,
        color: WALL,
        text,
    }
}

/// A flat cylinder of diameter `d` and height `h` at `at`.
fn disc(at: Vec2, d: f64, h: f64, color: Color) -> CylinderPrimitive {
    CylinderPrimitive {
        pose: pose(at),
        size: Vector3 { x: d, y: d, z: h },
        bottom_scale: 1.0,
        top_scale: 1.0,
        color,
    }
}

pub(super) fn scene_update(sc: &Scenario, ep: &EpisodeLog, t: usize, ns: u64) -> SceneUpdate {
    let p = sc.params();
    let f = &ep.frames[t];
    let h = sc.half_extent();
    let time = Time::from_nanos(ns);
    let size = f64::from((2.0 * p.agent_radius).max(0.04));
    let ball = |at: Vec2, color: Color| SpherePrimitive {
        pose: pose(at),
        size: Vector3 {
            x: size,
            y: size,
            z: size,
        },
        color,
    };
    // The capture circle as a flat translucent disc: a few numbers, where
    // a line loop would take dozens of points in every message.
    let reach = f64::from(2.0 * p.capture_radius);
    let corners = [
        Vec2::new(-h.x, -h.y),
        Vec2::new(h.x, -h.y),
        Vec2::new(h.x, h.y),
        Vec2::new(-h.x, h.y),
    ];
    let mut arena = SceneEntity::new(time, "arena".into());
    for o in sc.obstacles() {
        match o {
            Obstacle::Circle(c) => {
                arena
                    .cylinders
                    .push(disc(c.center, f64::from(2.0 * c.radius), 0.01, OBSTACLE))
            }
            Obstacle::Polygon(poly) => {
                let v = poly.vertices();
                // A fan from the first vertex fills a convex polygon.
                let fan = (1..v.len() - 1)
                    .flat_map(|k| [v[0], v[k], v[k + 1]])
                    .map(point)
                    .collect();
                arena.triangles.push(TrianglePrimitive {
                    pose: pose(Vec2::ZERO),
                    points: fan,
                    color: OBSTACLE,
                    colors: Vec::new(),
                    indices: Vec::new(),
                });
                arena.lines.push(line(2, v, 0.01, OBSTACLE));
            }
        }
    }
    arena.lines.push(line(2, &corners, 0.015, WALL));
    let mut entities = vec![arena];
    let first = t.saturating_sub(TRAIL - 1);
    let trail = |pick: &dyn Fn(&Frame) -> Vec2| -> Vec<Vec2> {
        ep.frames[first..=t].iter().map(pick).collect()
    };
    for (i, at) in f.pursuers.iter().enumerate() {
        let mut e = SceneEntity::new(time, format!("pursuer/{i}"));
        e.spheres.push(ball(*at, PURSUER));
        e.cylinders.push(disc(*at, reach, 0.002, CAPTURE));
        e.lines.push(line(
            0,
            &trail(&|fr: &Frame| fr.pursuers[i]),
            0.008,
            PURSUER,
        ));
        e.texts.push(text(*at, format!("P{i}")));
        entities.push(e);
    }
    for (j, at) in f.evaders.iter().enumerate() {
        let (color, label) = if f.captured[j] {
            (CAUGHT, format!("E{j} captured"))
        } else {
            (EVADER, format!("E{j}"))
        };
        let mut e = SceneEntity::new(time, format!("evader/{j}"));
        e.spheres.push(ball(*at, color));
        e.lines
            .push(line(0, &trail(&|fr: &Frame| fr.evaders[j]), 0.008, color));
        e.texts.push(text(*at, label));
        entities.push(e);
    }
    // A new episode clears the last one's entities.
    let deletions = if t == 0 {
        vec![SceneEntityDeletion {
            timestamp: time,
            kind: 1,
            id: String::new(),
        }]
    } else {
        Vec::new()
    };
    SceneUpdate {
        deletions,
        entities,
    }
}

pub(super) fn scene_schema() -> Value {
    let time = object(None, &[("sec", int()), ("nsec", int())]);
    let vec3 = nums(&["x", "y", "z"]);
    let pose = object(
        None,
        &[
            ("position", vec3.clone()),
            ("orientation", nums(&["x", "y", "z", "w"])),
        ],
    );
    let color = nums(&["r", "g", "b", "a"]);
    let colors = array(color.clone());
    let indices = array(int());
    let shape = |extra: &[(&str, Value)]| {
        let mut f = vec![
            ("pose", pose.clone()),
            ("size", vec3.clone()),
            ("color", color.clone()),
        ];
        f.extend(extra.iter().cloned());
        array(object(None, &f))
    };
    let entity = object(
        Some("foxglove.SceneEntity"),
        &[
            ("timestamp", time.clone()),
            ("frame_id", json!({"type": "string"})),
            ("id", json!({"type": "string"})),
            ("lifetime", time.clone()),
            ("frame_locked", json!({"type": "boolean"})),
            (
                "metadata",
                array(object(
                    None,
                    &[
                        ("key", json!({"type": "string"})),
                        ("value", json!({"type": "string"})),
                    ],
                )),
            ),
            ("arrows", array(json!({"type": "object"}))),
            ("cubes", shape(&[])),
            ("spheres", shape(&[])),
            (
                "cylinders",
                shape(&[("bottom_scale", num()), ("top_scale", num())]),
            ),
            (
                "lines",
                array(object(
                    None,
                    &[
                        ("type", json!({"type": "integer", "enum": [0, 1, 2]})),
                        ("pose", pose.clone()),
                        ("thickness", num()),
                        ("scale_invariant", json!({"type": "boolean"})),
                        ("points", array(vec3.clone())),
                        ("color", color.clone()),
                        ("colors", colors.clone()),
                        ("indices", indices.clone()),
                    ],
                )),
            ),
            (
                "triangles",
                array(object(
                    None,
                    &[
                        ("pose", pose.clone()),
                        ("points", array(vec3.clone())),
                        ("color", color.clone()),
                        ("colors", colors),
                        ("indices", indices),
                    ],
                )),
            ),
            (
                "texts",
                array(object(
                    None,
                    &[
                        ("pose", pose),
                        ("billboard", json!({"type": "boolean"})),
                        ("font_size", num()),
                        ("scale_invariant", json!({"type": "boolean"})),
                        ("color", color),
                        ("text", json!({"type": "string"})),
                    ],
                )),
            ),
            ("models", array(json!({"type": "object"}))),
        ],
    );
    let deletion = object(
        None,
        &[
            ("timestamp", time),
            ("type", json!({"type": "integer", "enum": [0, 1]})),
            ("id", json!({"type": "string"})),
        ],
    );
    object(
        Some("foxglove.SceneUpdate"),
        &[("deletions", array(deletion)), ("entities", array(entity))],
    )
}
