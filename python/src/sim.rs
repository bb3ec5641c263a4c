//! `quadbatch.Sim`: a batch of quadrotors ([`quadbatch::Sim`]) from Python.

use crate::arrays::{f32_matrix, matrix, rows, scalars, stacked, vector};
use crate::convert::{from_json, kwargs_json};
use crate::errors::{detached, IntoPyResult};
use numpy::{PyArray1, PyArray2};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use quadbatch::batch::Column;
use quadbatch::scenario::{Scenario, VehicleKind};
use quadbatch::{BackendKind, InitialState, PerDrone, Preset, QuadState, Setpoint, SimConfig};
use serde_json::Value;

/// Names of the per-drone metrics, in the column order of `Sim.metrics_array()`.
pub const METRIC_COLUMNS: [&str; 6] = ["active_time", "err_sq_int", "err_max", "effort", "sat_time", "settle_time"];

/// Names of the state components (`pos[0]` … `gust[2]`), in the column order of
/// `Sim.state_array()`.
pub fn state_columns() -> Vec<String> {
    QuadState::zeros(0).components().into_iter().map(|(name, _)| name).collect()
}

/// A batch of quadrotors in lockstep on the CPU (rayon) or the GPU (WGSL).
///
/// `Sim(drones=1, *, preset="crazyflie", backend="cpu", setpoint=None, yaw=0.0,
/// initial_position=None, initial_velocity=None, seed=None, **config)`: every keyword of
/// `config` is a field of the library's `SimConfig` (`dt`, `integrator`, `controller`,
/// `ctrl_decimation`, `settle_band`, `ground_z`, `max_position`, `max_rate`,
/// `feedforward`, `disturbance` as a dict); `seed` sets `disturbance.seed`. Positions are
/// shape `(3,)` (shared) or `(N, 3)` (one per drone). Bad values raise `ValueError`
/// naming the field.
#[pyclass(name = "Sim", module = "quadbatch._quadbatch")]
pub struct PySim {
    /// Boxed: the batch holds 64-byte-aligned SIMD lanes, and a Python object's storage
    /// is only 16-byte aligned.
    sim: Box<quadbatch::Sim>,
}

fn backend_kind(name: &str) -> PyResult<BackendKind> {
    BackendKind::from_name(name).ok_or_else(|| {
        PyValueError::new_err(format!(
            "invalid value for `backend`: got {name:?}, expected \"cpu\", \"gpu\" or \"auto\""
        ))
    })
}

fn drone_count(drones: i64) -> PyResult<usize> {
    usize::try_from(drones).ok().filter(|&n| n > 0).ok_or_else(|| {
        PyValueError::new_err(format!("invalid value for `drones`: got {drones}, expected at least 1 drone"))
    })
}

/// Setpoints from positions (`(3,)` or `(N, 3)`) and yaws (a number or `(N,)`).
fn setpoints(position: &Bound<'_, PyAny>, yaw: Option<&Bound<'_, PyAny>>, n: usize) -> PyResult<PerDrone<Setpoint>> {
    let pos = rows::<3>(position, "setpoint", n)?;
    let yaw = match yaw {
        Some(y) => scalars(y, "yaw", n)?,
        None => vec![0.0],
    };
    let count = pos.len().max(yaw.len());
    let sp: Vec<Setpoint> = (0..count).map(|i| Setpoint::at(pos[i % pos.len()], yaw[i % yaw.len()])).collect();
    Ok(if count == 1 { PerDrone::shared(sp[0]) } else { PerDrone::each(sp) })
}

#[pymethods]
impl PySim {
    #[new]
    #[pyo3(signature = (drones = 1, *, preset = None, backend = "cpu", setpoint = None, yaw = None, initial_position = None, initial_velocity = None, seed = None, **config))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        py: Python<'_>,
        drones: i64,
        preset: Option<&str>,
        backend: &str,
        setpoint: Option<&Bound<'_, PyAny>>,
        yaw: Option<&Bound<'_, PyAny>>,
        initial_position: Option<&Bound<'_, PyAny>>,
        initial_velocity: Option<&Bound<'_, PyAny>>,
        seed: Option<u64>,
        config: Option<&Bound<'_, PyDict>>,
    ) -> PyResult<Self> {
        let n = drone_count(drones)?;
        let mut cfg = kwargs_json(config)?;
        if let Some(seed) = seed {
            let d = cfg.entry("disturbance").or_insert_with(|| Value::Object(Default::default()));
            match d {
                Value::Object(m) => {
                    m.insert("seed".into(), seed.into());
                }
                _ => return Err(PyValueError::new_err("`disturbance` must be a dict of RandomDisturbance fields")),
            }
        }
        let cfg: SimConfig = from_json(Value::Object(cfg), "Sim config")?;
        let mut builder = quadbatch::Sim::builder(n).config(cfg).backend(backend_kind(backend)?);
        if let Some(p) = preset {
            let p: Preset = from_json(Value::String(p.to_string()), "preset")?;
            builder = builder.preset(p);
        }
        if setpoint.is_some() || yaw.is_some() {
            let default_pos = numpy::PyArray1::from_slice(py, &[0.0f32, 0.0, 1.0]).into_any();
            builder = builder.setpoints(setpoints(setpoint.unwrap_or(&default_pos), yaw, n)?);
        }
        if initial_position.is_some() || initial_velocity.is_some() {
            let pos = match initial_position {
                Some(p) => rows::<3>(p, "initial_position", n)?,
                None => vec![[0.0, 0.0, 1.0]],
            };
            let vel = match initial_velocity {
                Some(v) => rows::<3>(v, "initial_velocity", n)?,
                None => vec![[0.0; 3]],
            };
            let count = pos.len().max(vel.len());
            let init: Vec<InitialState> =
                (0..count).map(|i| InitialState::at(pos[i % pos.len()]).with_velocity(vel[i % vel.len()])).collect();
            builder = builder.initial(if count == 1 { PerDrone::shared(init[0]) } else { PerDrone::each(init) });
        }
        let sim = detached(py, move || builder.build())?;
        Ok(PySim { sim: Box::new(sim) })
    }

    /// A batch from a TOML scenario (the format of `quadbatch run`; quadrotor only).
    /// `backend` overrides the file's.
    #[staticmethod]
    #[pyo3(signature = (text, *, backend = None))]
    fn from_toml(py: Python<'_>, text: &str, backend: Option<&str>) -> PyResult<Self> {
        let mut scenario = Scenario::from_toml(text, std::path::Path::new("<toml>")).py()?;
        if scenario.vehicle_kind() != VehicleKind::Quadrotor {
            return Err(PyValueError::new_err(format!(
                "invalid value for `vehicle.kind`: got {:?}, expected \"quadrotor\" (quadbatch.Sim flies quadrotors)",
                scenario.vehicle_kind().name()
            )));
        }
        if let Some(b) = backend {
            scenario.backend = backend_kind(b)?;
        }
        let sim = detached(py, move || scenario.builder()?.build())?;
        Ok(PySim { sim: Box::new(sim) })
    }

    /// Advances every running drone by `steps` physics steps, with the GIL released.
    #[pyo3(signature = (steps = 1))]
    fn step(&mut self, py: Python<'_>, steps: u32) -> PyResult<()> {
        let sim = &mut self.sim;
        detached(py, move || sim.step(steps))
    }

    /// Number of drones.
    #[getter]
    fn drones(&self) -> usize {
        self.sim.drones()
    }

    fn __len__(&self) -> usize {
        self.sim.drones()
    }

    /// Physics steps taken so far.
    #[getter]
    fn steps_taken(&self) -> u64 {
        self.sim.steps_taken()
    }

    /// Simulated time (s).
    #[getter]
    fn time(&self) -> f64 {
        self.sim.time()
    }

    /// Physics time step (s).
    #[getter]
    fn dt(&self) -> f32 {
        self.sim.config().dt
    }

    /// `"cpu"` or `"gpu"`: the backend that runs the batch.
    #[getter]
    fn backend(&self) -> &'static str {
        self.sim.backend().name()
    }

    /// Which backend was picked and why, in words.
    #[getter]
    fn backend_note(&self) -> String {
        self.sim.backend_note().to_string()
    }

    /// The state as one array per component: `{"pos": (3, N), "vel": (3, N),
    /// "quat": (4, N) [x, y, z, w], "omega": (3, N), "rotor_speed": (4, N),
    /// "rotor_cmd": (4, N), "pos_int": (3, N), "gust": (3, N)}`, float32 copies
    /// (`state()["pos"][2]` is every drone's z).
    fn state<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let s = self.sim.state();
        let n = self.sim.drones();
        let out = PyDict::new(py);
        let fields: [(&str, &[Column]); 8] = [
            ("pos", &s.pos),
            ("vel", &s.vel),
            ("quat", &s.quat),
            ("omega", &s.omega),
            ("rotor_speed", &s.rotor_speed),
            ("rotor_cmd", &s.rotor_cmd),
            ("pos_int", &s.pos_int),
            ("gust", &s.gust),
        ];
        for (name, comps) in fields {
            out.set_item(name, matrix(py, comps.iter().flat_map(|c| c.iter().copied()).collect(), comps.len(), n))?;
        }
        Ok(out)
    }

    /// The state stacked into one `(N, 27)` float32 array (a copy), columns in the
    /// order of `quadbatch.STATE_COLUMNS`.
    fn state_array<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f32>> {
        stacked(py, self.sim.drones(), &self.sim.state().components())
    }

    /// The per-drone metrics, `{name: (N,) float32}` for the names of
    /// `quadbatch.METRIC_COLUMNS`, plus `"rms_error"` (m).
    fn metrics<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let m = self.sim.metrics();
        let out = PyDict::new(py);
        for (name, v) in m.components() {
            out.set_item(name, vector(py, v.to_vec()))?;
        }
        let rms: Vec<f32> = (0..self.sim.drones()).map(|i| m.rms_error(i)).collect();
        out.set_item("rms_error", vector(py, rms))?;
        Ok(out)
    }

    /// The metrics stacked into one `(N, 6)` float32 array (a copy), columns in the order
    /// of `quadbatch.METRIC_COLUMNS`.
    fn metrics_array<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f32>> {
        stacked(py, self.sim.drones(), &self.sim.metrics().components())
    }

    /// Status codes, `(N,)` uint32: 0 running, 1 diverged, 2 crashed, 3 done
    /// (`quadbatch.STATUS_NAMES`).
    fn status<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<u32>> {
        vector(py, self.sim.status_codes().to_vec())
    }

    /// Replaces the setpoints: positions `(3,)` (shared) or `(N, 3)`, yaw a number or
    /// `(N,)` (rad).
    #[pyo3(signature = (positions, yaw = None))]
    fn set_setpoints(&mut self, positions: &Bound<'_, PyAny>, yaw: Option<&Bound<'_, PyAny>>) -> PyResult<()> {
        let sp = setpoints(positions, yaw, self.sim.drones())?;
        self.sim.set_setpoints(sp).py()
    }

    /// Sets every rotor's commanded thrust (N) from a C-contiguous float32 array of shape
    /// `(N, 4)`, read in place; clamped to the rotor limits and held until changed (use
    /// `controller="direct"`).
    fn set_rotor_thrusts(&mut self, py: Python<'_>, thrusts: &Bound<'_, PyAny>) -> PyResult<()> {
        let n = self.sim.drones();
        let view = f32_matrix(thrusts, "thrusts", n, 4)?;
        let slice = view.as_slice().map_err(|e| PyValueError::new_err(format!("`thrusts`: {e}")))?;
        let sim = &mut self.sim;
        detached(py, move || sim.set_rotor_thrusts(slice))
    }

    /// Where drone `i` should be now (m).
    fn target_position(&self, i: usize) -> PyResult<[f32; 3]> {
        if i >= self.sim.drones() {
            return Err(PyValueError::new_err(format!("drone index {i} out of range (N = {})", self.sim.drones())));
        }
        Ok(self.sim.target_position(i))
    }

    fn __repr__(&self) -> String {
        format!(
            "Sim(drones={}, backend={:?}, dt={}, t={:.4})",
            self.sim.drones(),
            self.sim.backend().name(),
            self.sim.config().dt,
            self.sim.time()
        )
    }
}
