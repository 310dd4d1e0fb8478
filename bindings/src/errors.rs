//! The package's exceptions: each message names what is wrong.

use pyo3::create_exception;
use pyo3::exceptions::PyValueError;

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
