//! Actor files from Python: load, run (one observation or a batch), inspect
//! (layers as numpy arrays, metadata) and export numpy weights into the
//! core's format. Inference is the core's own `Actor::act`, so the actions are
//! the bits the firmware computes.

use crate::arrays::{f32_array, shape_text, to_numpy};
use crate::errors::ActorFileError;
use crate::scenario::Scenario;
use corral_core::{
    Activation, ActorMeta, BasePolicy, Init, LayerSpec, ObservationLayout, Placement,
    ScenarioSummary, encoded_len, write_actor,
};
use pyo3::exceptions::{
    PyFileNotFoundError, PyOSError, PyPermissionError, PyTypeError, PyValueError,
};
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict, PyList, PySequence, PyTuple};
use self_cell::self_cell;
use std::path::PathBuf;

type CoreActor<'a> = corral_core::Actor<'a>;

self_cell!(
    /// An actor file's bytes with the core's checked view of them.
    pub struct ActorCell {
        owner: Box<[u8]>,
        #[covariant]
        dependent: CoreActor,
    }
);

/// Batches at least this large run with the GIL released.
const DETACH_ROWS: usize = 64;

/// A trained actor: a small MLP read from an actor file (format version 1).
#[pyclass(frozen, module = "corral")]
pub struct Actor {
    cell: ActorCell,
}

impl Actor {
    /// Parses `bytes` into an actor, or the error naming what is wrong.
    pub fn parse(bytes: Vec<u8>) -> PyResult<Self> {
        ActorCell::try_new(bytes.into_boxed_slice(), |b| CoreActor::parse(b))
            .map(|cell| Self { cell })
            .map_err(|e| ActorFileError::new_err(e.to_string()))
    }

    /// As [`Actor::parse`], naming `origin` (a path) in the error.
    pub fn parse_named(bytes: Vec<u8>, origin: &str) -> PyResult<Self> {
        ActorCell::try_new(bytes.into_boxed_slice(), |b| CoreActor::parse(b))
            .map(|cell| Self { cell })
            .map_err(|e| ActorFileError::new_err(format!("{origin}: {e}")))
    }

    /// The core's view.
    pub fn core(&self) -> &CoreActor<'_> {
        self.cell.borrow_dependent()
    }
}

fn activation_name(a: Activation) -> &'static str {
    match a {
        Activation::Identity => "identity",
        Activation::Relu => "relu",
        Activation::Tanh => "tanh",
    }
}

/// Runs `actor` on `rows` observations of `len` values each: `width`
/// values a row, the command (2) or the raw outputs.
fn act_rows(actor: &CoreActor<'_>, data: &[f32], len: usize, raw: bool) -> PyResult<Vec<f32>> {
    let mut scratch = vec![0.0f32; actor.scratch_len()];
    let mut out = Vec::with_capacity(data.len() / len.max(1) * row_width(actor, raw));
    for (r, obs) in data.chunks_exact(len).enumerate() {
        let done = if raw {
            actor
                .forward(obs, &mut scratch)
                .map(|v| out.extend_from_slice(&v))
        } else {
            actor.act(obs, &mut scratch).map(|v| out.extend([v.x, v.y]))
        };
        done.map_err(|e| PyValueError::new_err(format!("obs row {r}: {e}")))?;
    }
    Ok(out)
}

/// Values per row of `act` (a command: 2) or `forward` (the network's
/// outputs: 2, or one score per evader for a target choice).
fn row_width(actor: &CoreActor<'_>, raw: bool) -> usize {
    if raw { actor.output_len() } else { 2 }
}

impl Actor {
    fn run<'py>(
        &self,
        py: Python<'py>,
        obs: &Bound<'py, PyAny>,
        raw: bool,
    ) -> PyResult<Bound<'py, PyAny>> {
        let arr = f32_array(obs, "obs")?;
        let len = self.core().observation_len();
        let rows = match arr.shape.as_slice() {
            [n] if *n == len => None,
            [b, n] if *n == len => Some(*b),
            _ => {
                return Err(PyValueError::new_err(format!(
                    "obs must have shape ({len},) or (N, {len}) for this actor, got {}",
                    shape_text(&arr.shape)
                )));
            }
        };
        let actor = self.core();
        let out = if rows.unwrap_or(1) >= DETACH_ROWS {
            py.detach(|| act_rows(actor, &arr.data, len, raw))?
        } else {
            act_rows(actor, &arr.data, len, raw)?
        };
        let width = row_width(actor, raw);
        Ok(match rows {
            None => to_numpy(py, &[width], out).into_any(),
            Some(b) => to_numpy(py, &[b, width], out).into_any(),
        })
    }
}

#[pymethods]
impl Actor {
    /// Parses an actor from the bytes of an actor file.
    #[new]
    fn py_new(data: &[u8]) -> PyResult<Self> {
        Self::parse(data.to_vec())
    }

    /// Parses an actor from the bytes of an actor file.
    #[staticmethod]
    fn from_bytes(data: &[u8]) -> PyResult<Self> {
        Self::parse(data.to_vec())
    }

    /// The velocity command for one observation (shape `(obs_dim,)`, giving
    /// `(2,)`) or a batch (shape `(N, obs_dim)`, giving `(N, 2)`), as the
    /// core computes it from the network's outputs and the base policy.
    fn act<'py>(&self, py: Python<'py>, obs: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyAny>> {
        self.run(py, obs, false)
    }

    /// The network's raw outputs (before the unit-disk limit): shape `(k,)`
    /// or `(N, k)`, `k` 2, or one score per evader for a target choice.
    fn forward<'py>(
        &self,
        py: Python<'py>,
        obs: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyAny>> {
        self.run(py, obs, true)
    }

    /// Values in one observation.
    #[getter]
    fn observation_len(&self) -> usize {
        self.core().observation_len()
    }

    /// Layer widths from the observation to the output, e.g. `[11, 64, 64, 2]`.
    #[getter]
    fn sizes(&self) -> Vec<usize> {
        let a = self.core();
        let mut sizes = vec![a.observation_len()];
        sizes.extend((0..a.layer_count()).filter_map(|k| a.layer(k).map(|l| l.outputs)));
        sizes
    }

    /// The layers in order: dicts with `weights` (float32, shape
    /// `(inputs, outputs)`, so a layer computes `x @ weights + biases`),
    /// `biases` (float32, `(outputs,)`) and `activation` (`"identity"`,
    /// `"relu"` or `"tanh"`). Copies: editing them does not change the actor.
    #[getter]
    fn layers<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
        let a = self.core();
        let list = PyList::empty(py);
        for k in 0..a.layer_count() {
            let l = a.layer(k).expect("k is below the layer count");
            let mut w = Vec::with_capacity(l.inputs * l.outputs);
            for i in 0..l.inputs {
                w.extend((0..l.outputs).map(|o| l.weight(i, o)));
            }
            let b: Vec<f32> = (0..l.outputs).map(|o| l.bias(o)).collect();
            let d = PyDict::new(py);
            d.set_item("weights", to_numpy(py, &[l.inputs, l.outputs], w))?;
            d.set_item("biases", to_numpy(py, &[l.outputs], b))?;
            d.set_item("activation", activation_name(l.activation))?;
            list.append(d)?;
        }
        Ok(list)
    }

    /// What the file records: `format_version`, `observation_layout`
    /// (`version`, `pursuers`, `evaders`, `obstacle_slots`, `length`),
    /// `agent` (the pursuer it was trained for, `None` when shared by the
    /// team), `run_id` (the training run), `base` (what the network's output
    /// corrects: `"none"` or `"greedy"`) and `scenario` (evader strategy,
    /// step limit, arena, speeds, dt, capture radius, and `starts`: how
    /// agents start, `None` in files older than format version 7).
    #[getter]
    fn metadata<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let m = self.core().meta();
        let d = PyDict::new(py);
        d.set_item("format_version", self.core().format_version())?;
        let layout = PyDict::new(py);
        layout.set_item("version", m.layout.version())?;
        layout.set_item("pursuers", m.layout.pursuers)?;
        layout.set_item("evaders", m.layout.evaders)?;
        layout.set_item("obstacle_slots", m.layout.obstacle_slots)?;
        layout.set_item("length", m.layout.len())?;
        d.set_item("observation_layout", layout)?;
        d.set_item("agent", m.agent)?;
        d.set_item("run_id", m.run_id)?;
        d.set_item("base", m.base.name())?;
        d.set_item("init", m.init.name())?;
        let s = PyDict::new(py);
        let sc = &m.scenario;
        s.set_item("evader", sc.evader.name())?;
        s.set_item("step_limit", sc.step_limit)?;
        s.set_item("arena_width", sc.arena_width)?;
        s.set_item("arena_height", sc.arena_height)?;
        s.set_item("pursuer_speed", sc.pursuer_speed)?;
        s.set_item("evader_speed", sc.evader_speed)?;
        s.set_item("dt", sc.dt)?;
        s.set_item("capture_radius", sc.capture_radius)?;
        let starts = sc
            .starts
            .map(|st| -> PyResult<Bound<'py, PyDict>> {
                let t = PyDict::new(py);
                match st.placement {
                    Placement::Uniform => t.set_item("placement", "uniform")?,
                    Placement::Ring {
                        evader_half_width,
                        pursuer_band,
                    } => {
                        let ring = PyDict::new(py);
                        ring.set_item("evader_half_width", evader_half_width)?;
                        ring.set_item("pursuer_band", pursuer_band)?;
                        let placement = PyDict::new(py);
                        placement.set_item("ring", ring)?;
                        t.set_item("placement", placement)?;
                    }
                }
                t.set_item("min_separation", st.min_separation)?;
                t.set_item("min_start_distance", st.min_start_distance)?;
                t.set_item("agent_radius", st.agent_radius)?;
                Ok(t)
            })
            .transpose()?;
        s.set_item("starts", starts)?;
        d.set_item("scenario", s)?;
        Ok(d)
    }

    /// The actor file's bytes (what `load_actor` read or `export_actor` wrote).
    fn to_bytes<'py>(&self, py: Python<'py>) -> Bound<'py, PyBytes> {
        PyBytes::new(py, self.cell.borrow_owner())
    }

    /// Whether this actor reads `scenario`'s observations.
    fn fits(&self, scenario: &Scenario) -> bool {
        self.core().check_scenario(scenario.core()).is_ok()
    }

    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyTuple>> {
        let py = slf.py();
        let ctor = py.get_type::<Self>();
        let args = PyTuple::new(py, [slf.get().to_bytes(py)])?;
        PyTuple::new(py, [ctor.into_any(), args.into_any()])
    }

    fn __eq__(&self, other: &Bound<'_, PyAny>) -> bool {
        other
            .cast::<Self>()
            .is_ok_and(|o| o.get().cell.borrow_owner() == self.cell.borrow_owner())
    }

    fn __hash__(&self) -> u64 {
        let b = self.cell.borrow_owner();
        // The stored CRC-32 covers everything before it.
        u64::from(u32::from_le_bytes([
            b[b.len() - 4],
            b[b.len() - 3],
            b[b.len() - 2],
            b[b.len() - 1],
        ]))
    }

    fn __repr__(&self) -> String {
        let m = self.core().meta();
        let acts: Vec<&str> = (0..self.core().layer_count())
            .filter_map(|k| self.core().layer(k).map(|l| activation_name(l.activation)))
            .collect();
        format!(
            "Actor(sizes={:?}, activations={acts:?}, layout={}v{}+{} obstacles, evader={}, agent={}, init={}, run_id={})",
            self.sizes(),
            m.layout.pursuers,
            m.layout.evaders,
            m.layout.obstacle_slots,
            m.scenario.evader.name(),
            m.agent.map_or("shared".to_string(), |a| a.to_string()),
            m.init.name(),
            m.run_id
        )
    }
}

fn io_error(path: &std::path::Path, e: &std::io::Error) -> PyErr {
    let msg = format!("reading actor file {}: {e}", path.display());
    match e.kind() {
        std::io::ErrorKind::NotFound => PyFileNotFoundError::new_err(msg),
        std::io::ErrorKind::PermissionDenied => PyPermissionError::new_err(msg),
        _ => PyOSError::new_err(msg),
    }
}

/// Loads an actor file (`actor.crla`). A malformed or corrupt file raises
/// `ActorFileError` naming what is wrong.
#[pyfunction]
pub fn load_actor(path: PathBuf) -> PyResult<Actor> {
    let bytes = std::fs::read(&path).map_err(|e| io_error(&path, &e))?;
    Actor::parse_named(bytes, &path.display().to_string())
}

struct LayerIn {
    weights: Vec<f32>,
    biases: Vec<f32>,
    inputs: usize,
    outputs: usize,
    activation: Activation,
}

fn parse_activation(obj: &Bound<'_, PyAny>, k: usize) -> PyResult<Activation> {
    let name: String = obj.extract().map_err(|_| {
        PyTypeError::new_err(format!(
            "layer {k}: activation must be a string (\"identity\", \"relu\" or \"tanh\")"
        ))
    })?;
    match name.as_str() {
        "identity" | "linear" | "none" => Ok(Activation::Identity),
        "relu" => Ok(Activation::Relu),
        "tanh" => Ok(Activation::Tanh),
        other => Err(PyValueError::new_err(format!(
            "layer {k}: unknown activation {other:?}, expected \"identity\", \"relu\" or \"tanh\""
        ))),
    }
}

fn parse_layer(item: &Bound<'_, PyAny>, k: usize) -> PyResult<LayerIn> {
    let (w, b, a) = if let Ok(d) = item.cast::<PyDict>() {
        let get = |key: &str| {
            d.get_item(key)?.ok_or_else(|| {
                PyValueError::new_err(format!("layer {k}: the dict has no {key:?} entry"))
            })
        };
        (get("weights")?, get("biases")?, get("activation")?)
    } else if let Ok(t) = item.cast::<PySequence>() {
        if t.len()? != 3 {
            return Err(PyValueError::new_err(format!(
                "layer {k}: expected (weights, biases, activation), got {} items",
                t.len()?
            )));
        }
        (t.get_item(0)?, t.get_item(1)?, t.get_item(2)?)
    } else {
        return Err(PyTypeError::new_err(format!(
            "layer {k}: expected a dict with weights, biases and activation or a (weights, biases, activation) tuple, got {}",
            item.get_type().name()?
        )));
    };
    let w = f32_array(&w, &format!("layer {k} weights"))?;
    let b = f32_array(&b, &format!("layer {k} biases"))?;
    let [inputs, outputs] = w.shape[..] else {
        return Err(PyValueError::new_err(format!(
            "layer {k} weights must be 2-D (inputs, outputs), got shape {}",
            shape_text(&w.shape)
        )));
    };
    if b.shape != [outputs] {
        return Err(PyValueError::new_err(format!(
            "layer {k} biases must have shape ({outputs},) to match the weights, got {}",
            shape_text(&b.shape)
        )));
    }
    Ok(LayerIn {
        weights: w.data,
        biases: b.data,
        inputs,
        outputs,
        activation: parse_activation(&a, k)?,
    })
}

/// Encodes numpy layers as an actor file for `scenario` and returns its bytes.
///
/// `layers` is a sequence of dicts with `weights` (float32, `(inputs,
/// outputs)`: a layer computes `x @ weights + biases`, so a PyTorch
/// `Linear`'s weight goes in transposed), `biases` (float32, `(outputs,)`)
/// and `activation`, or of `(weights, biases, activation)` tuples: the shape
/// of `Actor.layers`. The first layer reads the scenario's observation, the
/// last gives 2 outputs (one per evader for a target choice). `agent` is
/// the pursuer the actor is for (`None`: shared by the team); `run_id` is
/// recorded as the training run; `base` is what turns the outputs into a
/// command (`"greedy"`: a residual policy, whose command is greedy
/// pursuit's plus the outputs, limited to the unit disk; `"target-choice"`:
/// the heading toward the free evader scored highest).
#[pyfunction]
#[pyo3(signature = (layers, scenario, *, agent=None, run_id=0, base="none"))]
pub fn export_actor<'py>(
    py: Python<'py>,
    layers: &Bound<'py, PyAny>,
    scenario: &Scenario,
    agent: Option<i64>,
    run_id: u64,
    base: &str,
) -> PyResult<Bound<'py, PyBytes>> {
    let base = BasePolicy::from_name(base).ok_or_else(|| {
        let names: Vec<&str> = BasePolicy::ALL.iter().map(|b| b.name()).collect();
        PyValueError::new_err(format!(
            "base must be one of {}, got {base:?}",
            names.join(", ")
        ))
    })?;
    let seq = layers.cast::<PySequence>().map_err(|_| {
        PyTypeError::new_err(
            "layers must be a list of dicts or (weights, biases, activation) tuples",
        )
    })?;
    let parsed: Vec<LayerIn> = (0..seq.len()?)
        .map(|k| parse_layer(&seq.get_item(k)?, k))
        .collect::<PyResult<_>>()?;
    let s = scenario.core();
    let agent = match agent {
        None => None,
        Some(a) if (0..s.pursuers() as i64).contains(&a) => Some(a as u8),
        Some(a) => {
            return Err(PyValueError::new_err(format!(
                "agent must be None (shared) or a pursuer index 0 to {}, got {a}",
                s.pursuers() - 1
            )));
        }
    };
    let specs: Vec<LayerSpec<'_>> = parsed
        .iter()
        .map(|l| LayerSpec {
            inputs: l.inputs,
            outputs: l.outputs,
            activation: l.activation,
            weights: &l.weights,
            biases: &l.biases,
        })
        .collect();
    let meta = ActorMeta {
        layout: ObservationLayout::for_scenario(s),
        agent,
        scenario: ScenarioSummary::of(s),
        run_id,
        base,
        // Weights from Python: nothing says they were distilled.
        init: Init::Scratch,
    };
    let mut blob = vec![0u8; encoded_len(&meta, &specs)];
    let n = write_actor(&meta, &specs, &mut blob)
        .map_err(|e| ActorFileError::new_err(format!("cannot export the layers: {e}")))?;
    Ok(PyBytes::new(py, &blob[..n]))
}

/// Test reference: each observation row through a freshly parsed core actor,
/// one `Actor::act` call per row, returned as `(N, 2)` float32.
#[pyfunction]
pub fn _reference_actions<'py>(
    py: Python<'py>,
    blob: &[u8],
    obs: &Bound<'py, PyAny>,
) -> PyResult<Bound<'py, PyAny>> {
    let actor = CoreActor::parse(blob).map_err(|e| ActorFileError::new_err(e.to_string()))?;
    let arr = f32_array(obs, "obs")?;
    let len = actor.observation_len();
    let [rows, n] = arr.shape[..] else {
        return Err(PyValueError::new_err("obs must be 2-D"));
    };
    if n != len {
        return Err(PyValueError::new_err("obs rows have the wrong length"));
    }
    let mut out = Vec::with_capacity(rows * 2);
    for r in 0..rows {
        let mut scratch = vec![0.0f32; actor.scratch_len()];
        let v = actor
            .act(&arr.data[r * len..(r + 1) * len], &mut scratch)
            .map_err(|e| PyValueError::new_err(e.to_string()))?;
        out.extend([v.x, v.y]);
    }
    Ok(to_numpy(py, &[rows, 2], out).into_any())
}
