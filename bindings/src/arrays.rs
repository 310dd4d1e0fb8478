//! Numpy input checked once at the boundary: the dtype must be float32 and
//! the shape what the caller expects, or the error says what was expected.

use numpy::ndarray::{ArrayD, IxDyn};
use numpy::{
    IntoPyArray, PyArrayDescrMethods, PyArrayDyn, PyArrayMethods, PyUntypedArray,
    PyUntypedArrayMethods, dtype as np_dtype,
};
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;

/// A float32 array copied out of numpy, in C order.
pub struct F32Array {
    /// The shape.
    pub shape: Vec<usize>,
    /// The values, row-major.
    pub data: Vec<f32>,
}

/// Reads `obj` as a float32 numpy array; `what` names it in errors.
pub fn f32_array(obj: &Bound<'_, PyAny>, what: &str) -> PyResult<F32Array> {
    let Ok(untyped) = obj.cast::<PyUntypedArray>() else {
        let ty = obj.get_type().name()?;
        return Err(PyTypeError::new_err(format!(
            "{what} must be a numpy array of dtype float32, got {ty}"
        )));
    };
    let expected = np_dtype::<f32>(obj.py());
    if !untyped.dtype().is_equiv_to(&expected) {
        return Err(PyTypeError::new_err(format!(
            "{what} must have dtype float32, got {} (convert with .astype(numpy.float32))",
            untyped.dtype()
        )));
    }
    let typed = obj
        .cast::<PyArrayDyn<f32>>()
        .map_err(|_| PyTypeError::new_err(format!("{what} must have dtype float32")))?;
    let view = typed.try_readonly().map_err(|e| {
        PyValueError::new_err(format!("{what} cannot be read while it is borrowed: {e}"))
    })?;
    let view = view.as_array();
    Ok(F32Array {
        shape: view.shape().to_vec(),
        data: view.iter().copied().collect(),
    })
}

/// A new numpy array of `shape` holding `data` (row-major).
pub fn to_numpy<'py, T: numpy::Element>(
    py: Python<'py>,
    shape: &[usize],
    data: Vec<T>,
) -> Bound<'py, PyArrayDyn<T>> {
    ArrayD::from_shape_vec(IxDyn(shape), data)
        .expect("the shape matches the data")
        .into_pyarray(py)
}

/// `(a, b)` as Python would print a shape.
pub fn shape_text(shape: &[usize]) -> String {
    match shape {
        [one] => format!("({one},)"),
        _ => format!(
            "({})",
            shape
                .iter()
                .map(usize::to_string)
                .collect::<Vec<_>>()
                .join(", ")
        ),
    }
}
