//! The games Corral ships, as values: one table that the host's
//! `--scenario` names and the firmware's `CORRAL_SCENARIO` builds from, so a
//! preset is the same game on both.

use super::geometry::{GeometryError, MAX_POLYGON_VERTICES, Obstacle};
use super::params::{EvaderKind, Placement, ScenarioParams};
use super::scenario::{NO_OBSTACLE, Scenario, ScenarioError};
use crate::num::real::Vec2;

/// An obstacle as a preset writes it: checked when the scenario is built
/// ([`Obstacle::circle`], [`Obstacle::polygon`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Shape {
    /// A disc.
    Circle {
        /// Centre.
        center: [f32; 2],
        /// Radius.
        radius: f32,
    },
    /// A convex polygon, its vertices in either winding order.
    Polygon(&'static [[f32; 2]]),
}

impl Shape {
    /// The checked obstacle.
    pub fn obstacle(&self) -> Result<Obstacle, GeometryError> {
        match *self {
            Self::Circle { center, radius } => Obstacle::circle(Vec2::from(center), radius),
            Self::Polygon(points) => {
                let mut vertices = [Vec2::ZERO; MAX_POLYGON_VERTICES];
                let Some(slots) = vertices.get_mut(..points.len()) else {
                    return Err(GeometryError::VertexCount);
                };
                for (v, p) in slots.iter_mut().zip(points) {
                    *v = Vec2::from(*p);
                }
                Obstacle::polygon(slots)
            }
        }
    }
}

/// A shipped game.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Preset {
    /// Its name on the command line and in runs (`3v1-greedy`).
    pub name: &'static str,
    /// What it is, in a sentence or two.
    pub about: &'static str,
    /// Its values.
    pub params: ScenarioParams,
    /// Its obstacles.
    pub obstacles: &'static [Shape],
}

impl Preset {
    /// The preset's checked scenario, with room for `N` obstacles (the
    /// obstacles are built in that room too: a firmware keeps none).
    pub fn scenario<const N: usize>(&self) -> Result<Scenario<f32, N>, ScenarioError> {
        let mut obstacles = [NO_OBSTACLE; N];
        let Some(slots) = obstacles.get_mut(..self.obstacles.len()) else {
            return Err(ScenarioError {
                field: "obstacles",
                index: None,
                reason: "more obstacles than this build has room for",
            });
        };
        for (i, (slot, shape)) in slots.iter_mut().zip(self.obstacles).enumerate() {
            *slot = shape.obstacle().map_err(|_| ScenarioError {
                field: "obstacles",
                index: Some(i),
                reason: "is not a valid circle or convex polygon",
            })?;
        }
        Scenario::with_room(&self.params, slots)
    }
}

/// The preset named `name`.
#[must_use]
pub fn preset(name: &str) -> Option<&'static Preset> {
    PRESETS.iter().find(|p| p.name == name)
}

/// Calibrated starts of the presets without obstacles and of the corridors:
/// pursuers along the walls, evaders in the centre, every agent 0.2 from the
/// others, so how the pursuers close in matters (calibrated against the
/// paper's greedy row; `results/README.md`, "Calibration").
const fn calibrated(pursuers: usize, evaders: usize, evader: EvaderKind) -> ScenarioParams {
    let mut p = ScenarioParams::new(pursuers, evaders, evader);
    p.min_separation = 0.2;
    p.placement = Placement::Ring {
        evader_half_width: 0.3,
        pursuer_band: 0.2,
    };
    p
}

const OPEN: &str = "an open 2 x 2 arena, calibrated starts: pursuers along the walls, evaders \
                    in the centre, every agent 0.2 from the others";

/// Every shipped game.
pub const PRESETS: [Preset; 6] = [
    Preset {
        name: "3v1-greedy",
        about: OPEN,
        params: calibrated(3, 1, EvaderKind::Greedy),
        obstacles: &[],
    },
    Preset {
        name: "3v1-nonlinear",
        about: OPEN,
        params: calibrated(3, 1, EvaderKind::Nonlinear),
        obstacles: &[],
    },
    Preset {
        name: "4v2-greedy",
        about: OPEN,
        params: calibrated(4, 2, EvaderKind::Greedy),
        obstacles: &[],
    },
    Preset {
        name: "4v2-nonlinear",
        about: OPEN,
        params: calibrated(4, 2, EvaderKind::Nonlinear),
        obstacles: &[],
    },
    Preset {
        name: "4v2-obstacles",
        about: "two discs and two polygons in a 2 x 2 arena, starts anywhere",
        params: ScenarioParams::new(4, 2, EvaderKind::Greedy),
        obstacles: &[
            Shape::Circle {
                center: [-0.4, 0.35],
                radius: 0.22,
            },
            Shape::Circle {
                center: [0.45, -0.4],
                radius: 0.18,
            },
            Shape::Polygon(&[[0.2, 0.3], [0.6, 0.3], [0.6, 0.45], [0.2, 0.45]]),
            Shape::Polygon(&[[-0.6, -0.7], [-0.3, -0.5], [-0.55, -0.3]]),
        ],
    },
    Preset {
        name: "4v2-corridors",
        about: "a 2 x 2 arena split by three walls, each leaving a 0.2 gap at both ends, \
                where greedy pursuit gets stuck (the paper's Table II); calibrated starts",
        params: calibrated(4, 2, EvaderKind::Greedy),
        obstacles: &[
            Shape::Polygon(&[[-0.8, 0.46], [0.8, 0.46], [0.8, 0.54], [-0.8, 0.54]]),
            Shape::Polygon(&[[-0.8, -0.04], [0.8, -0.04], [0.8, 0.04], [-0.8, 0.04]]),
            Shape::Polygon(&[[-0.8, -0.54], [0.8, -0.54], [0.8, -0.46], [-0.8, -0.46]]),
        ],
    },
];
