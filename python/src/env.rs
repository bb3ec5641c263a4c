//! `quadbatch._quadbatch.RustVecEnv`: the Rust vectorized environment
//! ([`quadbatch::env::VecEnv`]) with numpy in and out. `quadbatch.VecEnv` (Python) wraps
//! it in gymnasium's conventions.

use crate::arrays::{f32_matrix, matrix, vector};
use crate::convert::{from_json, to_json};
use crate::errors::{detached, IntoPyResult};
use numpy::{PyArray1, PyArray2, PyArrayMethods, PyUntypedArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyTuple};
use quadbatch::env::{AutoReset, EndReason, EnvConfig, VecEnv};

/// Names of the termination reasons, indexed by the codes in `step`'s `reason` array.
pub fn reason_names() -> Vec<&'static str> {
    [
        EndReason::None,
        EndReason::Crashed,
        EndReason::Diverged,
        EndReason::OutOfBounds,
        EndReason::Tilted,
        EndReason::InvalidAction,
        EndReason::TimeLimit,
    ]
    .iter()
    .map(|r| r.name())
    .collect()
}

/// `num_envs` quadrotor environments stepped together in Rust.
///
/// `RustVecEnv(num_envs, config=None)`: `config` is a dict of `EnvConfig` fields (nested
/// tables as dicts); an unknown key or a bad value raises `ValueError` naming it.
#[pyclass(name = "RustVecEnv", module = "quadbatch._quadbatch")]
pub struct PyVecEnv {
    /// Boxed: the env's batch holds 64-byte-aligned SIMD lanes, and a Python object's
    /// storage is only 16-byte aligned.
    env: Box<VecEnv>,
}

fn env_count(num_envs: i64) -> PyResult<usize> {
    usize::try_from(num_envs).ok().filter(|&n| n > 0).ok_or_else(|| {
        PyValueError::new_err(format!("invalid value for `num_envs`: got {num_envs}, expected at least 1"))
    })
}

#[pymethods]
impl PyVecEnv {
    #[new]
    #[pyo3(signature = (num_envs = 1, config = None))]
    fn new(py: Python<'_>, num_envs: i64, config: Option<&Bound<'_, PyDict>>) -> PyResult<Self> {
        let n = env_count(num_envs)?;
        let config: EnvConfig = match config {
            None => EnvConfig::default(),
            Some(c) => from_json(to_json(c.as_any(), "")?, "env config")?,
        };
        let env = detached(py, move || VecEnv::new(n, config))?;
        Ok(PyVecEnv { env: Box::new(env) })
    }

    /// An environment from a TOML config (the `EnvConfig` tables).
    #[staticmethod]
    #[pyo3(signature = (num_envs, text))]
    fn from_toml(py: Python<'_>, num_envs: i64, text: &str) -> PyResult<Self> {
        let n = env_count(num_envs)?;
        let config = EnvConfig::from_toml(text).py()?;
        let env = detached(py, move || VecEnv::new(n, config))?;
        Ok(PyVecEnv { env: Box::new(env) })
    }

    /// Number of environments (drones).
    #[getter]
    fn num_envs(&self) -> usize {
        self.env.num_envs()
    }

    /// Observation columns per environment.
    #[getter]
    fn obs_dim(&self) -> usize {
        self.env.obs_dim()
    }

    /// Action components per environment.
    #[getter]
    fn action_dim(&self) -> usize {
        self.env.action_dim()
    }

    /// The autoreset mode: `"next-step"`, `"same-step"` or `"disabled"`.
    #[getter]
    fn autoreset(&self) -> &'static str {
        match self.env.config().autoreset {
            AutoReset::NextStep => "next-step",
            AutoReset::SameStep => "same-step",
            AutoReset::Disabled => "disabled",
        }
    }

    /// The seed of the current episodes' random streams.
    #[getter]
    fn seed(&self) -> u64 {
        self.env.seed()
    }

    /// One name per observation column.
    fn observation_names(&self) -> Vec<String> {
        self.env.observation_names()
    }

    /// `(low, high)`: float32 arrays of the bounds of each observation column (±inf
    /// where unbounded).
    fn observation_bounds<'py>(&self, py: Python<'py>) -> (Bound<'py, PyArray1<f32>>, Bound<'py, PyArray1<f32>>) {
        let (low, high) = self.env.observation_bounds();
        (vector(py, low), vector(py, high))
    }

    /// The config with every default filled in, as a dict.
    fn config(&self, py: Python<'_>) -> PyResult<Py<PyAny>> {
        let text = serde_json::to_string(self.env.config())
            .map_err(|e| PyValueError::new_err(format!("env config does not serialize: {e}")))?;
        Ok(py.import("json")?.call_method1("loads", (text,))?.unbind())
    }

    /// Starts new episodes and returns the observations, float32 `(num_envs, obs_dim)`.
    /// `seed` restarts the random streams (the same seed gives the same episodes);
    /// `mask` (bool, `(num_envs,)`) resets only the environments it marks.
    #[pyo3(signature = (seed = None, mask = None))]
    fn reset<'py>(
        &mut self,
        py: Python<'py>,
        seed: Option<u64>,
        mask: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyArray2<f32>>> {
        let (n, d) = (self.env.num_envs(), self.env.obs_dim());
        let mask: Option<Vec<bool>> = match mask {
            None => None,
            Some(m) if m.is_none() => None,
            Some(m) => {
                let np = py.import("numpy")?;
                let arr = np.call_method1("ascontiguousarray", (m, "bool"))?;
                let arr = arr
                    .cast::<numpy::PyArray1<bool>>()
                    .map_err(|_| PyValueError::new_err(format!("`reset_mask` must be a bool array of shape ({n},)")))?;
                if arr.shape() != [n] {
                    return Err(PyValueError::new_err(format!(
                        "`reset_mask` must be a bool array of shape ({n},); got shape {:?}",
                        arr.shape()
                    )));
                }
                Some(arr.to_vec().map_err(|e| PyValueError::new_err(format!("`reset_mask`: {e}")))?)
            }
        };
        let env = &mut self.env;
        let obs = detached(py, move || env.reset(seed, mask.as_deref()))?;
        Ok(matrix(py, obs, n, d))
    }

    /// One step of every environment. `actions`: a C-contiguous float32 array of shape
    /// `(num_envs, action_dim)`, read in place; values outside [-1, 1] are clipped and a
    /// non-finite one terminates that environment only. Returns the tuple `(obs, reward,
    /// terminated, truncated, final_obs, has_final_obs, episode_return, episode_length,
    /// reason)`, fresh arrays numpy owns (obs and final_obs `(num_envs, obs_dim)`
    /// float32; the rest `(num_envs,)`).
    fn step<'py>(&mut self, py: Python<'py>, actions: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyTuple>> {
        let (n, a, d) = (self.env.num_envs(), self.env.action_dim(), self.env.obs_dim());
        let view = f32_matrix(actions, "actions", n, a)?;
        let slice = view.as_slice().map_err(|e| PyValueError::new_err(format!("`actions`: {e}")))?;
        let env = &mut self.env;
        let r = detached(py, move || env.step(slice))?;
        PyTuple::new(
            py,
            [
                matrix(py, r.obs, n, d).into_any(),
                vector(py, r.reward).into_any(),
                vector(py, r.terminated).into_any(),
                vector(py, r.truncated).into_any(),
                matrix(py, r.final_obs, n, d).into_any(),
                vector(py, r.has_final_obs).into_any(),
                vector(py, r.episode_return).into_any(),
                vector(py, r.episode_length).into_any(),
                vector(py, r.reason).into_any(),
            ],
        )
    }

    /// Runs `steps` env steps with the same `actions` entirely in Rust (the GIL released)
    /// and returns the wall time in seconds: the Rust loop's throughput, to compare with
    /// a Python loop over `step` (`examples/python/bench.py`).
    fn benchmark(&mut self, py: Python<'_>, actions: &Bound<'_, PyAny>, steps: u32) -> PyResult<f64> {
        let (n, a, d) = (self.env.num_envs(), self.env.action_dim(), self.env.obs_dim());
        let view = f32_matrix(actions, "actions", n, a)?;
        let slice = view.as_slice().map_err(|e| PyValueError::new_err(format!("`actions`: {e}")))?;
        let env = &mut self.env;
        detached(py, move || {
            let start = std::time::Instant::now();
            for _ in 0..steps {
                // A fresh result each step, as `step` hands to Python.
                let r = env.step(slice)?;
                debug_assert_eq!(r.obs.len(), n * d);
            }
            Ok(start.elapsed().as_secs_f64())
        })
    }

    /// Where environment `i`'s drone should be now (m).
    fn target(&self, i: usize) -> PyResult<[f32; 3]> {
        if i >= self.env.num_envs() {
            return Err(PyValueError::new_err(format!("env index {i} out of range (N = {})", self.env.num_envs())));
        }
        Ok(self.env.target(i))
    }

    fn __repr__(&self) -> String {
        format!(
            "RustVecEnv(num_envs={}, obs_dim={}, action_dim={})",
            self.num_envs(),
            self.obs_dim(),
            self.action_dim()
        )
    }
}
