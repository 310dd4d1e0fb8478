//! The native half of the `corral` Python package (`corral._corral`): thin
//! wrappers over `corral-core` and `corral-trainer`. The Python half
//! (`python/corral/`) re-exports these names and adds the PettingZoo
//! environment.
//!
//! One module per concern: `errors` (the exceptions), `arrays` (checked
//! numpy input), `actor` (actor files: load, run, inspect, export),
//! `scenario` (presets and TOML), `play` (rollouts, evaluation and the
//! step-by-step game behind the environment).

mod actor;
mod arrays;
mod errors;
mod play;
mod scenario;

use pyo3::prelude::*;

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
        m.add(
            "ActorFileError",
            py.get_type::<crate::errors::ActorFileError>(),
        )?;
        m.add(
            "ScenarioError",
            py.get_type::<crate::errors::ScenarioError>(),
        )?;
        m.add("EVAL_SEED", corral_trainer::sim::eval::EVAL_SEED)?;
        m.add("ACTOR_FORMAT_VERSION", corral_core::ACTOR_FORMAT_VERSION)?;
        m.add(
            "OBSERVATION_LAYOUT_VERSION",
            corral_core::ObservationLayout::VERSION,
        )?;
        Ok(())
    }
}
