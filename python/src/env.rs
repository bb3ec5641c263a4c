//! `quadbatch._quadbatch.RustVecEnv` and `RustPlanarVecEnv`: the Rust vectorized
//! environments ([`quadbatch::env::VecEnv`], [`quadbatch::env::PlanarVecEnv`], both
//! [`Env<V>`]) with numpy in and out. `quadbatch.VecEnv` and `quadbatch.PlanarVecEnv`
//! (Python) wrap them in gymnasium's conventions.
//!
//! The work is written once, generic over the vehicle ([`EnvVehicle`]); a macro stamps
//! out the two Python classes (a `#[pyclass]` cannot be generic), each a thin list of
//! methods calling the generic functions.

use crate::arrays::{f32_matrix, matrix, vector};
use crate::convert::{from_json, to_json};
use crate::errors::{detached, IntoPyResult};
use numpy::{PyArray1, PyArray2, PyArrayMethods, PyUntypedArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyTuple};
use quadbatch::env::{AutoReset, EndReason, Env, EnvConfig, EnvVehicle, PlanarEnvConfig, PlanarVecEnv, VecEnv};
use serde::de::DeserializeOwned;
use serde::Serialize;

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

/// `num_envs` as a batch size (at least 1), or a `ValueError` naming it.
fn env_count(num_envs: &Bound<'_, PyAny>) -> PyResult<usize> {
    let n = integer(num_envs, "num_envs")?;
    usize::try_from(n)
        .ok()
        .filter(|&n| n > 0)
        .ok_or_else(|| PyValueError::new_err(format!("invalid value for `num_envs`: got {n}, expected at least 1")))
}

/// A Python integer (not a bool, float or string; numpy integers pass) as `i128`.
fn integer(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<i128> {
    let is_int = !obj.is_instance_of::<PyBool>() && obj.hasattr("__index__").unwrap_or(false);
    let value = if is_int { obj.call_method0("__index__").and_then(|i| i.extract::<i128>()).ok() } else { None };
    value.ok_or_else(|| {
        let ty = obj.get_type().name().map(|n| n.to_string()).unwrap_or_else(|_| "?".into());
        PyValueError::new_err(format!("invalid value for `{name}`: got {obj} (a {ty}), expected an integer"))
    })
}

/// A reset seed: `None`, or an integer in `[0, 2**64)`.
fn seed_value(seed: Option<&Bound<'_, PyAny>>) -> PyResult<Option<u64>> {
    match seed {
        None => Ok(None),
        Some(s) if s.is_none() => Ok(None),
        Some(s) => {
            let v = integer(s, "seed")?;
            u64::try_from(v).map(Some).map_err(|_| {
                PyValueError::new_err(format!("invalid value for `seed`: got {v}, expected an integer in [0, 2**64)"))
            })
        }
    }
}

/// A config dict (or `None`, the defaults) as the vehicle's config type.
fn config_from_dict<C: DeserializeOwned + Default>(config: Option<&Bound<'_, PyDict>>) -> PyResult<C> {
    match config {
        None => Ok(C::default()),
        Some(c) => from_json(to_json(c.as_any(), "")?, "env config"),
    }
}

/// A serde value (a config, parameters) as a Python dict through JSON.
fn as_dict<T: Serialize>(py: Python<'_>, value: &T, what: &str) -> PyResult<Py<PyAny>> {
    let text =
        serde_json::to_string(value).map_err(|e| PyValueError::new_err(format!("{what} does not serialize: {e}")))?;
    Ok(py.import("json")?.call_method1("loads", (text,))?.unbind())
}

/// The config's autoreset mode as in config files.
fn autoreset_name<V: EnvVehicle>(env: &Env<V>) -> &'static str {
    match V::common(env.config()).autoreset {
        AutoReset::NextStep => "next-step",
        AutoReset::SameStep => "same-step",
        AutoReset::Disabled => "disabled",
    }
}

/// `Env::reset` with a seed and a mask from Python.
fn reset_env<'py, V: EnvVehicle>(
    py: Python<'py>,
    env: &mut Env<V>,
    seed: Option<&Bound<'py, PyAny>>,
    mask: Option<&Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyArray2<f32>>>
where
    Env<V>: Send,
{
    let (n, d) = (env.num_envs(), env.obs_dim());
    let seed = seed_value(seed)?;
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
    let obs = detached(py, move || env.reset(seed, mask.as_deref()))?;
    Ok(matrix(py, obs, n, d))
}

/// `Env::step` on actions read in place, its result as a tuple of fresh arrays.
fn step_env<'py, V: EnvVehicle>(
    py: Python<'py>,
    env: &mut Env<V>,
    actions: &Bound<'py, PyAny>,
) -> PyResult<Bound<'py, PyTuple>>
where
    Env<V>: Send,
{
    let (n, a, d) = (env.num_envs(), env.action_dim(), env.obs_dim());
    let view = f32_matrix(actions, "actions", n, a)?;
    let slice = view.as_slice().map_err(|e| PyValueError::new_err(format!("`actions`: {e}")))?;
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

/// `steps` env steps with the same actions in Rust, the wall time in seconds.
fn benchmark_env<V: EnvVehicle>(
    py: Python<'_>,
    env: &mut Env<V>,
    actions: &Bound<'_, PyAny>,
    steps: u32,
) -> PyResult<f64>
where
    Env<V>: Send,
{
    let (n, a, d) = (env.num_envs(), env.action_dim(), env.obs_dim());
    let view = f32_matrix(actions, "actions", n, a)?;
    let slice = view.as_slice().map_err(|e| PyValueError::new_err(format!("`actions`: {e}")))?;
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

/// `i` as an environment index, or a `ValueError` for one out of range.
fn env_index<V: EnvVehicle>(env: &Env<V>, i: i64) -> PyResult<usize> {
    let n = env.num_envs();
    usize::try_from(i)
        .ok()
        .filter(|&i| i < n)
        .ok_or_else(|| PyValueError::new_err(format!("env index {i} out of range (N = {n})")))
}

/// One Python class over `Env<$vehicle>`: construction from a dict or TOML, and the
/// methods, each calling the generic functions above.
macro_rules! rust_env_class {
    ($(#[$doc:meta])* $class:ident, $name:literal, $env:ty, $config:ty) => {
        $(#[$doc])*
        #[pyclass(name = $name, module = "quadbatch._quadbatch")]
        pub struct $class {
            /// Boxed: the env's batch holds 64-byte-aligned SIMD lanes, and a Python
            /// object's storage is only 16-byte aligned.
            env: Box<$env>,
        }

        #[pymethods]
        impl $class {
            #[new]
            #[pyo3(signature = (num_envs = None, config = None))]
            fn new(
                py: Python<'_>,
                num_envs: Option<&Bound<'_, PyAny>>,
                config: Option<&Bound<'_, PyDict>>,
            ) -> PyResult<Self> {
                let n = match num_envs {
                    Some(x) => env_count(x)?,
                    None => 1,
                };
                let config: $config = config_from_dict(config)?;
                let env = detached(py, move || <$env>::new(n, config))?;
                Ok($class { env: Box::new(env) })
            }

            /// An environment from a TOML config (the config's tables); unknown keys
            /// and bad values raise `ValueError` naming them.
            #[staticmethod]
            #[pyo3(signature = (num_envs, text))]
            fn from_toml(py: Python<'_>, num_envs: &Bound<'_, PyAny>, text: &str) -> PyResult<Self> {
                let n = env_count(num_envs)?;
                let config = <$config>::from_toml(text).py()?;
                let env = detached(py, move || <$env>::new(n, config))?;
                Ok($class { env: Box::new(env) })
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
                autoreset_name(&*self.env)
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

            /// `(low, high)`: float32 arrays of the bounds of each observation column
            /// (±inf where unbounded).
            fn observation_bounds<'py>(
                &self,
                py: Python<'py>,
            ) -> (Bound<'py, PyArray1<f32>>, Bound<'py, PyArray1<f32>>) {
                let (low, high) = self.env.observation_bounds();
                (vector(py, low), vector(py, high))
            }

            /// The config with every default filled in, as a dict.
            fn config(&self, py: Python<'_>) -> PyResult<Py<PyAny>> {
                as_dict(py, self.env.config(), "env config")
            }

            /// The nominal physical parameters (the config's `params`, or its preset's),
            /// as a dict; randomization scales them per episode.
            fn nominal_params(&self, py: Python<'_>) -> PyResult<Py<PyAny>> {
                as_dict(py, &self.env.config().nominal_params(), "params")
            }

            /// Episodes environment `i` has started since its streams were last seeded
            /// (construction counts as a reset with the config's seed).
            fn episodes_started(&self, i: i64) -> PyResult<u32> {
                Ok(self.env.episodes_started(env_index(&*self.env, i)?))
            }

            /// Starts new episodes and returns the observations, float32 `(num_envs,
            /// obs_dim)`. `seed` restarts the random streams (the same seed gives the
            /// same episodes); `mask` (bool, `(num_envs,)`) resets only the environments
            /// it marks.
            #[pyo3(signature = (seed = None, mask = None))]
            fn reset<'py>(
                &mut self,
                py: Python<'py>,
                seed: Option<&Bound<'py, PyAny>>,
                mask: Option<&Bound<'py, PyAny>>,
            ) -> PyResult<Bound<'py, PyArray2<f32>>> {
                reset_env(py, &mut *self.env, seed, mask)
            }

            /// One step of every environment. `actions`: a C-contiguous float32 array of
            /// shape `(num_envs, action_dim)`, read in place; values outside [-1, 1] are
            /// clipped and a non-finite one terminates that environment only. Returns the
            /// tuple `(obs, reward, terminated, truncated, final_obs, has_final_obs,
            /// episode_return, episode_length, reason)`, fresh arrays numpy owns (obs and
            /// final_obs `(num_envs, obs_dim)` float32; the rest `(num_envs,)`).
            fn step<'py>(&mut self, py: Python<'py>, actions: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyTuple>> {
                step_env(py, &mut *self.env, actions)
            }

            /// Runs `steps` env steps with the same `actions` entirely in Rust (the GIL
            /// released) and returns the wall time in seconds: the Rust loop's
            /// throughput, to compare with a Python loop over `step`
            /// (`examples/python/bench.py`).
            fn benchmark(&mut self, py: Python<'_>, actions: &Bound<'_, PyAny>, steps: u32) -> PyResult<f64> {
                benchmark_env(py, &mut *self.env, actions, steps)
            }

            /// Where environment `i`'s drone should be now (m; the planar drone's
            /// `[x, y, 0]`).
            fn target(&self, i: i64) -> PyResult<[f32; 3]> {
                Ok(self.env.target(env_index(&*self.env, i)?))
            }

            fn __repr__(&self) -> String {
                format!(
                    "{}(num_envs={}, obs_dim={}, action_dim={})",
                    $name,
                    self.num_envs(),
                    self.obs_dim(),
                    self.action_dim()
                )
            }
        }
    };
}

rust_env_class!(
    /// `num_envs` quadrotor environments stepped together in Rust.
    ///
    /// `RustVecEnv(num_envs, config=None)`: `config` is a dict of `EnvConfig` fields
    /// (nested tables as dicts); an unknown key or a bad value raises `ValueError`
    /// naming it. Built like the Rust `VecEnv::new`: already reset with the config's
    /// seed, so a `reset()` without a seed starts each drone's second episode.
    PyVecEnv,
    "RustVecEnv",
    VecEnv,
    EnvConfig
);

rust_env_class!(
    /// `num_envs` planar-drone environments stepped together in Rust.
    ///
    /// `RustPlanarVecEnv(num_envs, config=None)`: `config` is a dict of
    /// `PlanarEnvConfig` fields (nested tables as dicts); an unknown key or a bad value
    /// raises `ValueError` naming it. Built like the Rust `PlanarVecEnv::new`: already
    /// reset with the config's seed.
    PyPlanarVecEnv,
    "RustPlanarVecEnv",
    PlanarVecEnv,
    PlanarEnvConfig
);
