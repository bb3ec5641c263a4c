//! numpy in and out. Inputs on the hot path (actions, rotor thrusts) are read in place
//! from C-contiguous `float32` arrays of the exact shape, or refused with a `ValueError`
//! that names the shape and dtype expected; outputs are Rust vectors numpy takes over
//! without a copy.

use numpy::ndarray::{Array2, ShapeBuilder};
use numpy::{
    PyArray1, PyArray2, PyArrayDescrMethods, PyArrayDyn, PyArrayMethods, PyReadonlyArray2, PyUntypedArray,
    PyUntypedArrayMethods,
};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use quadbatch::batch::Column;

/// `obj` as a read-only view of a C-contiguous `float32` array of shape `(rows, cols)`,
/// without copying. Anything else (another dtype or byte order, another shape, a
/// strided or Fortran-ordered view, a list) is a `ValueError` naming what is expected.
pub fn f32_matrix<'py>(
    obj: &Bound<'py, PyAny>,
    name: &str,
    rows: usize,
    cols: usize,
) -> PyResult<PyReadonlyArray2<'py, f32>> {
    let expected = format!("a C-contiguous numpy array of shape ({rows}, {cols}) and dtype float32");
    let arr = obj.cast::<PyUntypedArray>().map_err(|_| {
        let ty = obj.get_type().name().map(|n| n.to_string()).unwrap_or_else(|_| "?".into());
        PyValueError::new_err(format!("`{name}` must be {expected}; got a {ty}"))
    })?;
    let dtype = arr.dtype();
    if !dtype.is_equiv_to(&numpy::dtype::<f32>(obj.py())) {
        return Err(PyValueError::new_err(format!(
            "`{name}` must be {expected}; got dtype {} (convert with np.asarray(x, dtype=np.float32))",
            dtype.str()?
        )));
    }
    if arr.shape() != [rows, cols] {
        return Err(PyValueError::new_err(format!("`{name}` must be {expected}; got shape {:?}", arr.shape())));
    }
    if !arr.is_c_contiguous() {
        return Err(PyValueError::new_err(format!(
            "`{name}` must be {expected}; got a non-contiguous array (use np.ascontiguousarray(x))"
        )));
    }
    let typed = obj.cast::<PyArray2<f32>>().map_err(|e| PyValueError::new_err(format!("`{name}`: {e}")))?;
    typed.try_readonly().map_err(|e| PyValueError::new_err(format!("`{name}`: {e}")))
}

/// `obj` (anything `numpy.asarray` takes) as `float32` values and their shape, copied.
/// For inputs off the hot path: setpoints, initial positions.
pub fn f32_values(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<(Vec<f32>, Vec<usize>)> {
    let np = obj.py().import("numpy")?;
    let arr = np
        .call_method1("ascontiguousarray", (obj, "float32"))
        .map_err(|e| PyValueError::new_err(format!("`{name}` must be an array of numbers: {e}")))?;
    let arr = arr.cast::<PyArrayDyn<f32>>().map_err(|e| PyValueError::new_err(format!("`{name}`: {e}")))?;
    let ro = arr.try_readonly().map_err(|e| PyValueError::new_err(format!("`{name}`: {e}")))?;
    let values = ro.as_slice().map_err(|e| PyValueError::new_err(format!("`{name}`: {e}")))?.to_vec();
    Ok((values, ro.shape().to_vec()))
}

/// `obj` as rows of `K` values: shape `(K,)` (one row, shared) or `(n, K)` (one per drone).
pub fn rows<const K: usize>(obj: &Bound<'_, PyAny>, name: &str, n: usize) -> PyResult<Vec<[f32; K]>> {
    let (values, shape) = f32_values(obj, name)?;
    let ok = shape == [K] || shape == [n, K];
    if !ok {
        return Err(PyValueError::new_err(format!(
            "`{name}` must have shape ({K},) (shared) or ({n}, {K}) (one row per drone); got shape {shape:?}"
        )));
    }
    Ok(values
        .chunks_exact(K)
        .map(|c| {
            let mut row = [0.0; K];
            row.copy_from_slice(c);
            row
        })
        .collect())
}

/// `obj` as one value (shape `()`) or one per drone (shape `(n,)`).
pub fn scalars(obj: &Bound<'_, PyAny>, name: &str, n: usize) -> PyResult<Vec<f32>> {
    let (values, shape) = f32_values(obj, name)?;
    if !(shape.is_empty() || shape == [n] || shape == [1]) {
        return Err(PyValueError::new_err(format!(
            "`{name}` must be a number or have shape ({n},) (one per drone); got shape {shape:?}"
        )));
    }
    Ok(values)
}

/// A row-major `rows × cols` matrix handed to numpy without a copy.
pub fn matrix<'py, T: numpy::Element>(
    py: Python<'py>,
    data: Vec<T>,
    rows: usize,
    cols: usize,
) -> Bound<'py, PyArray2<T>> {
    debug_assert_eq!(data.len(), rows * cols);
    match Array2::from_shape_vec((rows, cols).into_shape_with_order(), data) {
        Ok(a) => PyArray2::from_owned_array(py, a),
        // Unreachable for a correct length; an empty array rather than a panic.
        Err(_) => PyArray2::zeros(py, [0, cols], false),
    }
}

/// Structure-of-arrays components (`(name, values)`, `n` values each) stacked into an
/// `(n, components)` matrix, one row per drone and one column per component in order,
/// handed to numpy without a further copy.
pub fn stacked<'py>(py: Python<'py>, n: usize, components: &[(String, &Column)]) -> Bound<'py, PyArray2<f32>> {
    let d = components.len();
    let mut data = vec![0.0f32; n * d];
    for (k, (_, values)) in components.iter().enumerate() {
        for (i, &x) in values.iter().take(n).enumerate() {
            data[i * d + k] = x;
        }
    }
    matrix(py, data, n, d)
}

/// A vector handed to numpy without a copy.
pub fn vector<T: numpy::Element>(py: Python<'_>, data: Vec<T>) -> Bound<'_, PyArray1<T>> {
    PyArray1::from_vec(py, data)
}
