//! What every backend knows about a vehicle ([`BatchVehicle`]) and the batch it
//! advances ([`Batch`]): per-drone constants (the *model*: parameters, gains, references,
//! trajectory tables; 1 or N values each) kept apart from the per-drone *data* (state,
//! metrics, status, step counter), each versioned on its own ([`Versions`]), as MuJoCo
//! keeps `mjModel` apart from `mjData` (Todorov, Erez & Tassa 2012).
//!
//! The CPU layer (`cpu::CpuVehicle`) and the GPU layer (`gpu::GpuVehicle`) extend
//! [`BatchVehicle`] with what they run; `sim::Vehicle` adds what the builder validates.

use super::{Metrics, SimConfig, METRIC_FLOATS};
use crate::trajectory::{find_segment, sample_position, seg_tau, TrajHeader, TrajSegment, Trajectory};

/// The layout of a vehicle's batch: its structure-of-arrays state and its per-drone
/// constants, and what the reduction and the observations read from them.
pub trait BatchVehicle: Sized + Send + Sync + std::fmt::Debug + 'static {
    /// The host state: one [`Column`](crate::batch::Column) per component (structure of
    /// arrays).
    type State: Clone + std::fmt::Debug + Send + Sync;
    /// The per-drone constant arrays (1 or N values each) the step reads.
    type Constants: Clone + std::fmt::Debug + Send + Sync;
    /// In words, for messages (e.g. `"quadrotor"`).
    const NAME: &'static str;
    /// Rotors per drone: `Σ T_i²` at hover is `(m g)² / ROTORS`.
    const ROTORS: usize;
    /// Position coordinates (3, or 2 in the plane).
    const DIMS: usize;
    /// `f32` components of the state per drone.
    const STATE_COMPONENTS: usize;
    /// Number of per-drone constant arrays (each versioned on its own).
    const CONSTANT_ARRAYS: usize;
    /// The rotor-command components of the state, in the state's component order (what
    /// `set_rotor_thrusts` writes).
    const ROTOR_COMMAND_COMPONENTS: std::ops::Range<usize>;
    /// The per-drone constant array that holds the setpoints (what `set_setpoints`
    /// writes).
    const REFERENCE_ARRAY: usize;

    /// Component `axis` (< [`BatchVehicle::DIMS`]) of every drone's position.
    fn position(state: &Self::State, axis: usize) -> &[f32];
    /// Mass of drone `i` (kg).
    fn mass(constants: &Self::Constants, i: usize) -> f32;
    /// Setpoint position of drone `i` (m; `z = 0` in the plane).
    fn setpoint_position(constants: &Self::Constants, i: usize) -> [f32; 3];
    /// Bytes of the per-drone constants actually stored.
    fn constants_bytes(constants: &Self::Constants) -> usize;
    /// Why the vehicle's step cannot run these settings, if it cannot (e.g. a
    /// controller it lacks, or one whose gains are missing).
    fn unsupported(config: &SimConfig, constants: &Self::Constants) -> Option<String>;
}

/// The trajectory tables of a batch: one header per trajectory, segments back to back in
/// drone order (empty: the drones fly their setpoints).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct TrajTables {
    /// One header per trajectory.
    pub headers: Vec<TrajHeader>,
    /// The segments of every trajectory, back to back.
    pub segments: Vec<TrajSegment>,
}

impl TrajTables {
    /// The tables of a set of trajectories (the planar drone records `has_yaw` but does
    /// not use it).
    pub fn of(trajectories: &[Trajectory]) -> TrajTables {
        let mut headers = Vec::with_capacity(trajectories.len());
        let mut segments = Vec::new();
        for t in trajectories {
            headers.push(TrajHeader {
                first: segments.len() as u32,
                count: t.segments().len() as u32,
                has_yaw: t.has_yaw() as u32,
                pad: 0,
            });
            segments.extend_from_slice(t.segments());
        }
        TrajTables { headers, segments }
    }

    /// True without trajectories.
    pub fn is_empty(&self) -> bool {
        self.headers.is_empty()
    }

    /// Position of drone `i`'s trajectory at time `t` (s), if the batch has trajectories.
    pub fn position(&self, i: usize, t: f32) -> Option<[f32; 3]> {
        if self.headers.is_empty() {
            return None;
        }
        let h = &self.headers[i % self.headers.len()];
        let segs = &self.segments[h.first as usize..(h.first + h.count) as usize];
        let seg = &segs[find_segment(segs, t)];
        Some(sample_position(&seg.coeffs, seg_tau(seg, t)))
    }
}

/// Change counters of a batch, so that a device-resident copy uploads only what the host
/// changed: each per-drone constant array, the trajectory tables, each state component,
/// and the data as a whole (state, metrics and status).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Versions {
    /// One counter per per-drone constant array.
    pub constants: Vec<u64>,
    /// The trajectory tables.
    pub trajectories: u64,
    /// One counter per state component (state component order).
    pub state: Vec<u64>,
    /// State, metrics and status as a whole (e.g. a new batch).
    pub data: u64,
}

impl Versions {
    fn new(constant_arrays: usize, state_components: usize) -> Self {
        Versions { constants: vec![0; constant_arrays], trajectories: 0, state: vec![0; state_components], data: 0 }
    }
}

/// Everything a backend advances: the per-drone constants (model) and the per-drone data
/// (state, metrics, status, step counter) of `V` drones.
#[derive(Clone, Debug)]
pub struct Batch<V: BatchVehicle> {
    pub(crate) drones: usize,
    pub(crate) constants: V::Constants,
    pub(crate) traj: TrajTables,
    pub(crate) config: SimConfig,
    pub(crate) state: V::State,
    pub(crate) metrics: Metrics,
    pub(crate) status: Vec<u32>,
    pub(crate) step: u64,
    /// Id of drone 0 in the random streams (drone `i` draws with id `id_offset + i`).
    pub(crate) id_offset: u32,
    pub(crate) versions: Versions,
    /// Drones whose row the host changed one at a time since the last upload (see
    /// [`RowEdits`](super::RowEdits)); only a device backend reads it.
    pub(crate) rows: super::RowEdits,
}

impl<V: BatchVehicle> Batch<V> {
    /// A batch at step 0, every drone running, metrics zero.
    pub(crate) fn new(
        constants: V::Constants,
        traj: TrajTables,
        config: SimConfig,
        state: V::State,
        drones: usize,
        id_offset: u32,
    ) -> Self {
        Batch {
            drones,
            constants,
            traj,
            config,
            state,
            metrics: Metrics::zeros(drones),
            status: vec![super::Status::Running as u32; drones],
            step: 0,
            id_offset,
            versions: Versions::new(V::CONSTANT_ARRAYS, V::STATE_COMPONENTS),
            rows: super::RowEdits::default(),
        }
    }

    /// Number of drones.
    pub fn drones(&self) -> usize {
        self.drones
    }
    /// The settings.
    pub fn config(&self) -> &SimConfig {
        &self.config
    }
    /// Physics steps taken so far.
    pub fn steps_taken(&self) -> u64 {
        self.step
    }
    /// The per-drone constants.
    pub fn constants(&self) -> &V::Constants {
        &self.constants
    }
    /// The trajectory tables.
    pub fn trajectories(&self) -> &TrajTables {
        &self.traj
    }
    /// The state.
    pub fn state(&self) -> &V::State {
        &self.state
    }
    /// The metrics.
    pub fn metrics(&self) -> &Metrics {
        &self.metrics
    }
    /// The status codes.
    pub fn status_codes(&self) -> &[u32] {
        &self.status
    }
    /// Random-stream id of drone 0.
    pub fn id_offset(&self) -> u32 {
        self.id_offset
    }
    /// The change counters.
    pub fn versions(&self) -> &Versions {
        &self.versions
    }
    /// The per-drone row edits waiting for an upload to the device.
    pub fn row_edits(&self) -> &super::RowEdits {
        &self.rows
    }
    /// Simulated time (s).
    pub fn time(&self) -> f64 {
        self.step as f64 * self.config.dt as f64
    }

    /// Host memory of the batch (bytes): state, metrics and status, plus the per-drone
    /// constants actually stored (1 or N of each).
    pub fn memory_bytes(&self) -> usize {
        self.drones * 4 * (V::STATE_COMPONENTS + METRIC_FLOATS + 1) + V::constants_bytes(&self.constants)
    }

    /// Where drone `i` should be now (m): its trajectory's position at the current time,
    /// or its setpoint's position (`z = 0` in the plane).
    pub fn target_position(&self, i: usize) -> [f32; 3] {
        let p = match self.traj.position(i, self.time() as f32) {
            Some(p) => p,
            None => return V::setpoint_position(&self.constants, i),
        };
        if V::DIMS == 2 {
            [p[0], p[1], 0.0]
        } else {
            p
        }
    }

    /// Marks per-drone constant array `k` as changed by the host.
    pub(crate) fn touch_constants(&mut self, k: usize) {
        self.versions.constants[k] += 1;
    }

    /// Marks the data as a whole (state, metrics and status) as changed by the host.
    pub(crate) fn touch_data(&mut self) {
        self.versions.data += 1;
    }

    /// Marks state components `components` (state component order) as changed by the host.
    pub(crate) fn touch_state(&mut self, components: std::ops::Range<usize>) {
        for c in components {
            self.versions.state[c] += 1;
        }
    }

    /// The per-gain-set statistics of gain sets of `reps` consecutive drones, on the host
    /// in `f64` (see [`reduce_host`](super::reduce::reduce_host)): final errors measured
    /// from drone 0's target, `Σ T_i²` at hover `(m g)² / ROTORS` with each drone's mass.
    pub fn reduce_gain_sets(&self, reps: usize) -> Vec<super::reduce::GainSetStats> {
        let target = self.target_position(0);
        let final_error = |i: usize| {
            (0..V::DIMS).map(|k| (V::position(&self.state, k)[i] as f64 - target[k] as f64).powi(2)).sum::<f64>().sqrt()
        };
        let hover = |i: usize| (V::mass(&self.constants, i) as f64 * crate::model::GRAVITY).powi(2) / V::ROTORS as f64;
        super::reduce::reduce_host(&self.metrics, &self.status, reps, final_error, hover)
    }
}

/// The gust force drone `id` starts with: a draw from the process's stationary
/// distribution (σ per axis), so a run starts in steady gusts rather than calm. The
/// planar drone takes its x and y.
pub fn gust_start(config: &SimConfig, id: u32) -> [f32; 3] {
    let d = &config.disturbance;
    if !d.has_gust() {
        return [0.0; 3];
    }
    let key = crate::rng::drone_key(d.seed, id);
    std::array::from_fn(|a| {
        d.gust_std[a] * crate::rng::normal_fast_keyed(key, 0, crate::rng::streams::GUST_INIT + a as u32)
    })
}
