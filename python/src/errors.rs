//! The library's [`quadbatch::Error`] as Python exceptions, and Rust calls that can
//! neither panic across the boundary nor hold the GIL while they compute.

use pyo3::exceptions::{PyOSError, PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use quadbatch::Error;

/// Bad input (a value, a length, a config key, a batch too large for the memory there
/// is, a design without solution) is a `ValueError` with the library's message, which
/// names the field; a file that cannot be read or written an `OSError`; a backend
/// failure a `RuntimeError`.
pub fn to_py(e: Error) -> PyErr {
    let message = e.to_string();
    match e {
        Error::InvalidValue { .. }
        | Error::PerDroneLength { .. }
        | Error::Length { .. }
        | Error::SingularMixer { .. }
        | Error::Config { .. }
        | Error::Design { .. }
        | Error::OutOfMemory { .. } => PyValueError::new_err(message),
        Error::Io { .. } => PyOSError::new_err(message),
        Error::Backend { .. } => PyRuntimeError::new_err(message),
        _ => PyRuntimeError::new_err(message),
    }
}

/// Converts a result of the library.
pub trait IntoPyResult<T> {
    /// [`to_py`] on the error.
    fn py(self) -> PyResult<T>;
}

impl<T> IntoPyResult<T> for quadbatch::Result<T> {
    fn py(self) -> PyResult<T> {
        self.map_err(to_py)
    }
}

/// Runs `f` with the GIL released (other Python threads run meanwhile, and rayon's
/// workers use every core), turning a panic into a `RuntimeError` instead of letting
/// it unwind into Python.
pub fn detached<T, F>(py: Python<'_>, f: F) -> PyResult<T>
where
    F: FnOnce() -> quadbatch::Result<T> + Send,
    T: Send,
{
    py.detach(|| std::panic::catch_unwind(std::panic::AssertUnwindSafe(f)))
        .map_err(|panic| PyRuntimeError::new_err(format!("internal error in quadbatch: {}", panic_message(&panic))))?
        .py()
}

fn panic_message(panic: &Box<dyn std::any::Any + Send>) -> String {
    if let Some(s) = panic.downcast_ref::<&str>() {
        s.to_string()
    } else if let Some(s) = panic.downcast_ref::<String>() {
        s.clone()
    } else {
        "a panic".to_string()
    }
}
