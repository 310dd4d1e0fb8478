//! Scenarios from Python: the trainer's presets and TOML files, with every
//! field readable.

use crate::errors::ScenarioError;
use corral_core::{EvaderKind, ObservationLayout, Obstacle, PRESETS};
use corral_trainer::scenario_file::{self, NamedScenario};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList, PyTuple};
use std::path::PathBuf;

/// A validated scenario: team sizes, arena, speeds, timing, capture rule and
/// obstacles.
#[pyclass(frozen, module = "corral")]
pub struct Scenario {
    named: NamedScenario,
}

impl Scenario {
    /// The core's scenario.
    pub fn core(&self) -> &corral_core::Scenario {
        &self.named.scenario
    }
}

fn load_error(e: &anyhow::Error) -> PyErr {
    ScenarioError::new_err(format!("{e:#}"))
}

#[pymethods]
impl Scenario {
    /// Loads a preset (`"3v1"` or `"4v2"` with `evader`, or a full name such as
    /// `"3v1-greedy"` or `"4v2-obstacles"`) or a TOML file in the presets'
    /// format. The short forms default to the greedy evader, as `corral` does.
    #[new]
    #[pyo3(signature = (spec=PathBuf::from("3v1"), evader=None))]
    fn py_new(spec: PathBuf, evader: Option<&str>) -> PyResult<Self> {
        let spec = spec.to_string_lossy().into_owned();
        let evader = evader
            .map(|e| {
                EvaderKind::from_name(e).ok_or_else(|| {
                    ScenarioError::new_err(format!(
                        "evader must be \"greedy\" or \"nonlinear\", got {e:?}"
                    ))
                })
            })
            .transpose()?;
        scenario_file::load(&spec, evader)
            .map(|named| Self { named })
            .map_err(|e| load_error(&e))
    }

    /// Parses scenario TOML text (the presets' format); `name` names it in errors.
    #[staticmethod]
    #[pyo3(signature = (text, name="<string>"))]
    fn from_toml(text: &str, name: &str) -> PyResult<Self> {
        scenario_file::parse(text, name)
            .map(|named| Self { named })
            .map_err(|e| load_error(&e))
    }

    /// The names of the shipped presets.
    #[staticmethod]
    fn presets() -> Vec<&'static str> {
        PRESETS.iter().map(|p| p.name).collect()
    }

    /// Preset name or file stem.
    #[getter]
    fn name(&self) -> &str {
        &self.named.name
    }

    /// The scenario as TOML text, every key written out: `from_toml` reads
    /// it back as the same game.
    #[getter]
    fn source(&self) -> PyResult<String> {
        self.named.to_toml().map_err(|e| load_error(&e))
    }

    /// Number of pursuers.
    #[getter]
    fn pursuers(&self) -> usize {
        self.core().pursuers()
    }

    /// Number of evaders.
    #[getter]
    fn evaders(&self) -> usize {
        self.core().evaders()
    }

    /// The evaders' strategy: `"greedy"` or `"nonlinear"`.
    #[getter]
    fn evader(&self) -> &'static str {
        self.core().params().evader.name()
    }

    /// Arena width (x extent, centred on the origin).
    #[getter]
    fn arena_width(&self) -> f32 {
        self.core().params().arena_width
    }

    /// Arena height (y extent, centred on the origin).
    #[getter]
    fn arena_height(&self) -> f32 {
        self.core().params().arena_height
    }

    /// Pursuers' maximum speed, units per second.
    #[getter]
    fn pursuer_speed(&self) -> f32 {
        self.core().params().pursuer_speed
    }

    /// Evaders' maximum speed, units per second.
    #[getter]
    fn evader_speed(&self) -> f32 {
        self.core().params().evader_speed
    }

    /// Seconds per step.
    #[getter]
    fn dt(&self) -> f32 {
        self.core().params().dt
    }

    /// An evader is captured when a pursuer ends a step within this distance.
    #[getter]
    fn capture_radius(&self) -> f32 {
        self.core().params().capture_radius
    }

    /// The episode ends after this many steps.
    #[getter]
    fn step_limit(&self) -> usize {
        self.core().params().step_limit
    }

    /// Smallest distance between any two agents at the start.
    #[getter]
    fn min_separation(&self) -> f32 {
        self.core().params().min_separation
    }

    /// Smallest distance between an evader and any pursuer at the start.
    #[getter]
    fn min_start_distance(&self) -> f32 {
        self.core().params().min_start_distance
    }

    /// Agent radius (teammate contact and clearance from obstacles).
    #[getter]
    fn agent_radius(&self) -> f32 {
        self.core().params().agent_radius
    }

    /// Obstacles observed per pursuer (the nearest ones, at most 4).
    #[getter]
    fn obstacle_slots(&self) -> usize {
        self.core().obstacle_slots()
    }

    /// Values in one pursuer's observation.
    #[getter]
    fn observation_len(&self) -> usize {
        ObservationLayout::for_scenario(self.core()).len()
    }

    /// The obstacles: `{"circle": {"center": (x, y), "radius": r}}` or
    /// `{"polygon": [(x, y), ...]}` dicts, as in the TOML.
    #[getter]
    fn obstacles<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
        let list = PyList::empty(py);
        for o in self.core().obstacles() {
            let d = PyDict::new(py);
            match o {
                Obstacle::Circle(c) => {
                    let inner = PyDict::new(py);
                    inner.set_item("center", (c.center.x, c.center.y))?;
                    inner.set_item("radius", c.radius)?;
                    d.set_item("circle", inner)?;
                }
                Obstacle::Polygon(p) => {
                    let v: Vec<(f32, f32)> = p.vertices().iter().map(|v| (v.x, v.y)).collect();
                    d.set_item("polygon", v)?;
                }
            }
            list.append(d)?;
        }
        Ok(list)
    }

    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyTuple>> {
        let py = slf.py();
        let ctor = py.get_type::<Self>().getattr("from_toml")?;
        let s = slf.get();
        let text = s.named.to_toml().map_err(|e| load_error(&e))?;
        let args = PyTuple::new(py, [text.as_str(), s.named.name.as_str()])?;
        PyTuple::new(py, [ctor, args.into_any()])
    }

    fn __eq__(&self, other: &Bound<'_, PyAny>) -> bool {
        other
            .cast::<Self>()
            .is_ok_and(|o| o.get().named.scenario == self.named.scenario)
    }

    fn __repr__(&self) -> String {
        format!(
            "Scenario(name={:?}, pursuers={}, evaders={}, evader={:?}, obstacles={}, step_limit={})",
            self.named.name,
            self.pursuers(),
            self.evaders(),
            self.evader(),
            self.core().obstacles().len(),
            self.step_limit()
        )
    }
}
