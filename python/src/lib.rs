//! `quadbatch._quadbatch`: the Python bindings of quadbatch. The Rust library is the only
//! implementation; this crate converts between Python and Rust values, maps the library's
//! errors to Python exceptions and releases the GIL while Rust computes. The pure Python
//! package around it (`python/quadbatch/`) adds the gymnasium and Stable-Baselines3
//! wrappers.

mod arrays;
mod convert;
mod env;
mod errors;
mod sim;
mod sweep;

use pyo3::prelude::*;

/// The compiled core of the `quadbatch` package.
#[pymodule]
fn _quadbatch(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add("STATE_COLUMNS", sim::state_columns())?;
    m.add("METRIC_COLUMNS", sim::METRIC_COLUMNS.to_vec())?;
    m.add("STATUS_NAMES", vec!["running", "diverged", "crashed", "done"])?;
    m.add_class::<sim::PySim>()?;
    m.add("REASON_NAMES", env::reason_names())?;
    m.add_class::<env::PyVecEnv>()?;
    m.add_class::<env::PyPlanarVecEnv>()?;
    m.add_function(wrap_pyfunction!(sweep::sweep, m)?)?;
    Ok(())
}
