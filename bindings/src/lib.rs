//! The native half of the `corral` Python package (`corral._corral`): thin
//! wrappers over `corral-core` and `corral-trainer`. The Python half
//! (`python/corral/`) re-exports these names and adds the PettingZoo
//! environment.
//!
//! One module per concern: `arrays` (checked numpy input), `actor` (actor
//! files: load, run, inspect, export), `scenario` (presets and TOML), `play`
//! (rollouts, evaluation and the step-by-step game behind the environment).

mod actor;
mod arrays;
mod play;
mod scenario;

use pyo3::create_exception;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

create_exception!(
    corral,
    ActorFileError,
    PyValueError,
    "An actor file that is malformed, corrupt or does not fit the scenario; the message names what is wrong."
);
create_exception!(
    corral,
    ScenarioError,
    PyValueError,
    "A scenario that cannot be loaded or played; the message names the field."
);

pub use corral_trainer::sim::eval::EVAL_SEED;

/// Corral's actors and game from Python.
#[pymodule]
mod _corral {
    #[pymodule_export]
    use crate::actor::{_reference_actions, Actor, export_actor, load_actor};
    #[pymodule_export]
    use crate::play::{Game, evaluate, rollout};
    #[pymodule_export]
    use crate::scenario::Scenario;

    use pyo3::prelude::*;

    #[pymodule_init]
    fn init(m: &Bound<'_, PyModule>) -> PyResult<()> {
        let py = m.py();
        m.add("ActorFileError", py.get_type::<crate::ActorFileError>())?;
        m.add("ScenarioError", py.get_type::<crate::ScenarioError>())?;
        m.add("EVAL_SEED", crate::EVAL_SEED)?;
        m.add("ACTOR_FORMAT_VERSION", corral_core::ACTOR_FORMAT_VERSION)?;
        m.add(
            "OBSERVATION_LAYOUT_VERSION",
            corral_core::ObservationLayout::VERSION,
        )?;
        Ok(())
    }
}
