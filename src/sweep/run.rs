//! Running a sweep: gain sets × repetitions laid out as batches of at most `max_batch`
//! drones, flown on a backend, each batch reduced per gain set before the next is built,
//! so host memory is bounded by the batch size whatever the sweep's size.
//!
//! Drone `r` of gain set `g` has the global index `j = g · R + r` (`R` repetitions). Its
//! gusts and impulses are keyed by `j` (the batch's `drone_id_offset` is the global index
//! of its first drone), and its spread of parameters and start by `r` (common random
//! numbers, the default) or by `j`: nothing depends on how the sweep is cut into batches
//! or shards.

use super::sample::{derived_seed, gain_sets, SALT_SPREAD};
use super::spec::{SweepSpec, TaskKind};
use super::stats::{GainSetStats, Metric, Summary, METRICS};
use crate::batch::{InitialState, PerDrone, Status};
use crate::control::{Gains, Setpoint};
use crate::error::{Error, Result};
use crate::model::{Disturbance, QuadParams, GRAVITY};
use crate::rng::uniform_range;
use crate::sim::{BackendKind, Sim};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

/// Default largest batch (drones built and flown at once): about 0.8 GB of host memory.
pub const DEFAULT_MAX_BATCH: usize = 1 << 20;

/// A slice of the gain sets: shard `index` of `count` (0-based) runs gain sets
/// `[⌊index·G/count⌋, ⌊(index+1)·G/count⌋)`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Shard {
    /// Which shard, `0 ≤ index < count`.
    pub index: u32,
    /// Number of shards (≥ 1).
    pub count: u32,
}

impl Default for Shard {
    fn default() -> Self {
        Shard { index: 0, count: 1 }
    }
}

impl Shard {
    /// A checked shard.
    pub fn new(index: u32, count: u32) -> Result<Shard> {
        if count == 0 || index >= count {
            return Err(Error::invalid("shard", format!("{index}/{count}"), "i/n with 0 <= i < n"));
        }
        Ok(Shard { index, count })
    }

    /// The gain sets `[start, end)` of this shard out of `total`.
    pub fn range(&self, total: u64) -> (u64, u64) {
        let at = |i: u64| (i as u128 * total as u128 / self.count as u128) as u64;
        (at(self.index as u64), at(self.index as u64 + 1))
    }
}

impl std::fmt::Display for Shard {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}

impl std::str::FromStr for Shard {
    type Err = Error;
    /// Parses `i/n`.
    fn from_str(s: &str) -> Result<Shard> {
        let bad = || Error::invalid("shard", s, "i/n with 0 <= i < n, e.g. 0/4");
        let (i, n) = s.split_once('/').ok_or_else(bad)?;
        Shard::new(i.trim().parse().map_err(|_| bad())?, n.trim().parse().map_err(|_| bad())?).map_err(|_| bad())
    }
}

/// How to run a sweep.
#[derive(Clone, Debug)]
pub struct RunOptions {
    /// Backend; `None` uses the spec's.
    pub backend: Option<BackendKind>,
    /// Most drones in one batch (≥ the spec's repetitions).
    pub max_batch: usize,
    /// The slice of gain sets to run.
    pub shard: Shard,
    /// Physics steps per call into the engine (progress and Ctrl-C are checked between).
    pub steps_per_call: u32,
    /// A GPU context to run on (instead of creating one).
    #[cfg(feature = "gpu")]
    pub gpu_context: Option<std::sync::Arc<crate::gpu::GpuContext>>,
}

impl Default for RunOptions {
    fn default() -> Self {
        RunOptions {
            backend: None,
            max_batch: DEFAULT_MAX_BATCH,
            shard: Shard::default(),
            steps_per_call: 250,
            #[cfg(feature = "gpu")]
            gpu_context: None,
        }
    }
}

/// Where a running sweep stands (passed to the progress callback after every call).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Progress {
    /// Drones whose flight has finished.
    pub drones_done: u64,
    /// Drones in this shard.
    pub drones_total: u64,
    /// Drone-steps simulated so far.
    pub drone_steps_done: u64,
    /// Drone-steps in this shard.
    pub drone_steps_total: u64,
    /// Wall-clock time since the start (s).
    pub elapsed_s: f64,
}

/// One gain set's result.
#[derive(Clone, Debug, PartialEq)]
pub struct GainSetResult {
    /// Index of the gain set in the whole sweep.
    pub index: u64,
    /// The swept gains' values.
    pub gains: Vec<f32>,
    /// Failures and metric summaries.
    pub stats: GainSetStats,
    /// Its cost under the spec's `[cost]`.
    pub cost: f64,
}

/// How a run went.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RunInfo {
    /// Backend that ran it: `cpu` or `gpu`.
    pub backend: String,
    /// Which device and why (e.g. why `auto` fell back to the CPU).
    pub backend_note: String,
    /// Rayon threads.
    pub threads: usize,
    /// The shard that ran.
    pub shard: Shard,
    /// Gain sets in the whole sweep.
    pub gain_sets_total: u64,
    /// This shard's gain sets, `[start, end)`.
    pub gain_set_range: [u64; 2],
    /// Gain sets finished (less than the range when stopped early).
    pub gain_sets_done: u64,
    /// True if the run was stopped before its last batch.
    pub partial: bool,
    /// Drones per gain set.
    pub repetitions: u32,
    /// Physics steps per drone.
    pub steps: u64,
    /// Drones flown.
    pub drones: u64,
    /// Drones × steps flown.
    pub drone_steps: u64,
    /// Batches flown.
    pub batches: u64,
    /// Largest batch allowed.
    pub max_batch: usize,
    /// Wall-clock time of the whole run (s), setup and reduction included.
    pub wall_s: f64,
    /// Wall-clock time spent stepping (s).
    pub stepping_s: f64,
    /// `drone_steps / wall_s`.
    pub drone_steps_per_s: f64,
}

/// A finished (or stopped) run: one result per gain set flown, by index.
#[derive(Clone, Debug, PartialEq)]
pub struct SweepOutcome {
    /// Results, in gain-set order.
    pub rows: Vec<GainSetResult>,
    /// How it went.
    pub info: RunInfo,
}

/// Stream numbers of the per-drone spread (seed: [`SALT_SPREAD`]).
mod stream {
    pub const MASS: u32 = 0;
    pub const INERTIA: u32 = 1;
    pub const THRUST_COEFF: u32 = 2;
    pub const TAU_UP: u32 = 3;
    pub const TAU_DOWN: u32 = 4;
    pub const ARM: u32 = 5;
    pub const POSITION: u32 = 6; // 6, 7, 8
    pub const VELOCITY: u32 = 9; // 9, 10, 11
    pub const ROLL: u32 = 12;
    pub const PITCH: u32 = 13;
    pub const YAW: u32 = 14;
    pub const WIND: u32 = 15; // 15, 16, 17
}

/// The per-drone spread of one sweep: drone `key`'s parameters, start and wind.
struct Spread<'a> {
    spec: &'a SweepSpec,
    nominal: QuadParams,
    seed: u64,
}

impl Spread<'_> {
    /// `U(−half, half)` on `stream` for drone `key` (exactly 0 when `half` is 0).
    fn u(&self, key: u32, stream: u32, half: f32) -> f32 {
        if half > 0.0 {
            uniform_range(self.seed, key, 0, stream, -half, half)
        } else {
            0.0
        }
    }

    fn params(&self, key: u32) -> QuadParams {
        let r = &self.spec.randomize;
        let mut p = self.nominal;
        p.mass *= 1.0 + self.u(key, stream::MASS, r.mass);
        let si = 1.0 + self.u(key, stream::INERTIA, r.inertia);
        p.inertia = p.inertia.map(|j| j * si);
        p.thrust_coeff *= 1.0 + self.u(key, stream::THRUST_COEFF, r.thrust_coeff);
        p.tau_up *= 1.0 + self.u(key, stream::TAU_UP, r.rotor_tau);
        p.tau_down *= 1.0 + self.u(key, stream::TAU_DOWN, r.rotor_tau);
        let arm = 1.0 + self.u(key, stream::ARM, r.arm_length);
        for rotor in &mut p.rotors {
            rotor.position = rotor.position.map(|x| x * arm);
        }
        p
    }

    fn initial(&self, key: u32) -> InitialState {
        let (r, t) = (&self.spec.randomize, &self.spec.task);
        let u = |s: u32, half: f32| self.u(key, s, half);
        InitialState {
            position: std::array::from_fn(|k| t.start[k] + u(stream::POSITION + k as u32, r.position[k])),
            velocity: std::array::from_fn(|k| u(stream::VELOCITY + k as u32, r.velocity[k])),
            attitude: euler_zyx(u(stream::ROLL, r.tilt), u(stream::PITCH, r.tilt), u(stream::YAW, r.yaw)),
            omega: [0.0; 3],
        }
    }

    fn wind(&self, key: u32) -> Disturbance {
        let (r, d) = (&self.spec.randomize, &self.spec.disturbance);
        Disturbance {
            force: std::array::from_fn(|k| d.wind[k] + self.u(key, stream::WIND + k as u32, r.wind[k])),
            torque: [0.0; 3],
        }
    }
}

/// The quaternion `[x, y, z, w]` of `R_z(ψ) R_y(θ) R_x(φ)`.
fn euler_zyx(roll: f32, pitch: f32, yaw: f32) -> [f32; 4] {
    let (sx, cx) = (0.5 * roll as f64).sin_cos();
    let (sy, cy) = (0.5 * pitch as f64).sin_cos();
    let (sz, cz) = (0.5 * yaw as f64).sin_cos();
    [
        (sx * cy * cz - cx * sy * sz) as f32,
        (cx * sy * cz + sx * cy * sz) as f32,
        (cx * cy * sz - sx * sy * cz) as f32,
        (cx * cy * cz + sx * sy * sz) as f32,
    ]
}

/// Runs the sweep (its `opts.shard` slice). `stop` is polled between batches: once set,
/// the run ends after the current batch and returns what it has, marked partial.
pub fn run(
    spec: &SweepSpec,
    opts: &RunOptions,
    stop: &AtomicBool,
    mut progress: impl FnMut(&Progress),
) -> Result<SweepOutcome> {
    let start = Instant::now();
    spec.validate(std::path::Path::new("<spec>"))?;
    let sets = gain_sets(spec)?;
    let total = sets.len() as u64;
    let reps = spec.repetitions()? as u64;
    let steps = spec.steps();
    let (lo, hi) = opts.shard.range(total);
    if opts.max_batch < reps as usize {
        return Err(Error::invalid(
            "max_batch",
            opts.max_batch,
            format!("at least sweep.repetitions ({reps}): a gain set's drones fly in one batch"),
        ));
    }
    let sets_per_batch = (opts.max_batch as u64 / reps).max(1);
    let backend = opts.backend.unwrap_or(spec.backend);
    let engine = Engine::new(backend, opts)?;

    let nominal = spec.params();
    let spread = Spread { spec, nominal, seed: derived_seed(spec.seed, SALT_SPREAD) };
    let config = spec.config();
    let target = spec.task.setpoint();
    let setpoint = Setpoint::at(target, spec.task.yaw);
    debug_assert!(spec.task.kind != TaskKind::Trajectory);

    let mut info = RunInfo {
        backend: String::new(),
        backend_note: engine.fallback_note.clone(),
        threads: rayon::current_num_threads(),
        shard: opts.shard,
        gain_sets_total: total,
        gain_set_range: [lo, hi],
        gain_sets_done: 0,
        partial: false,
        repetitions: reps as u32,
        steps,
        drones: 0,
        drone_steps: 0,
        batches: 0,
        max_batch: opts.max_batch,
        wall_s: 0.0,
        stepping_s: 0.0,
        drone_steps_per_s: 0.0,
    };
    let mut rows = Vec::with_capacity((hi - lo) as usize);
    let drones_total = (hi - lo) * reps;
    let mut g0 = lo;
    while g0 < hi {
        if stop.load(Ordering::Relaxed) {
            info.partial = true;
            break;
        }
        let g1 = (g0 + sets_per_batch).min(hi);
        let n = ((g1 - g0) * reps) as usize;
        let first = g0 * reps;
        let key = |i: usize| -> u32 {
            if spec.randomize.common {
                (i as u64 % reps) as u32
            } else {
                (first + i as u64) as u32
            }
        };
        let r = &spec.randomize;
        let params = if r.spreads_params() {
            PerDrone::each((0..n).into_par_iter().map(|i| spread.params(key(i))).collect())
        } else {
            PerDrone::shared(nominal)
        };
        let masses: Vec<f32> = params.values().iter().map(|p| p.mass).collect();
        let gains: Vec<Gains> = (0..n).map(|i| sets.gains((g0 + i as u64 / reps) as usize)).collect();
        let initial = if r.spreads_initial() {
            PerDrone::each((0..n).into_par_iter().map(|i| spread.initial(key(i))).collect())
        } else {
            PerDrone::shared(spread.initial(0))
        };
        let wind = if r.spreads_wind() {
            PerDrone::each((0..n).into_par_iter().map(|i| spread.wind(key(i))).collect())
        } else {
            PerDrone::shared(spread.wind(0))
        };
        let mut builder = Sim::builder(n)
            .params(params)
            .gains(PerDrone::each(gains))
            .setpoints(setpoint)
            .initial(initial)
            .disturbances(wind)
            .config(config)
            .drone_id_offset(first as u32);
        builder = engine.configure(builder);
        let mut sim = builder.build()?;
        if info.backend.is_empty() {
            info.backend = sim.backend().name().to_string();
            info.backend_note = join_notes(sim.backend_note(), &engine.fallback_note);
        }

        let t0 = Instant::now();
        let mut done = 0u64;
        while done < steps {
            let k = (steps - done).min(opts.steps_per_call.max(1) as u64) as u32;
            sim.step_on_device(k)?;
            done += k as u64;
            progress(&Progress {
                drones_done: info.drones,
                drones_total,
                drone_steps_done: info.drone_steps + done * n as u64,
                drone_steps_total: drones_total * steps,
                elapsed_s: start.elapsed().as_secs_f64(),
            });
        }
        sim.sync()?;
        info.stepping_s += t0.elapsed().as_secs_f64();

        let stats = reduce(&sim, &masses, target, reps as usize);
        for (s, st) in stats.into_iter().enumerate() {
            let g = g0 + s as u64;
            let cost = st.cost(&spec.cost);
            rows.push(GainSetResult { index: g, gains: sets.row(g as usize).to_vec(), stats: st, cost });
        }
        info.batches += 1;
        info.drones += n as u64;
        info.drone_steps += n as u64 * steps;
        info.gain_sets_done += g1 - g0;
        g0 = g1;
        progress(&Progress {
            drones_done: info.drones,
            drones_total,
            drone_steps_done: info.drone_steps,
            drone_steps_total: drones_total * steps,
            elapsed_s: start.elapsed().as_secs_f64(),
        });
    }
    if info.backend.is_empty() {
        info.backend = backend.name().to_string();
    }
    info.wall_s = start.elapsed().as_secs_f64();
    info.drone_steps_per_s = info.drone_steps as f64 / info.wall_s.max(1e-9);
    Ok(SweepOutcome { rows, info })
}

fn join_notes(a: &str, b: &str) -> String {
    if b.is_empty() || a.contains(b) {
        a.to_string()
    } else {
        format!("{a} ({b})")
    }
}

/// The engine every batch is built on: one GPU context for the whole run.
struct Engine {
    backend: BackendKind,
    fallback_note: String,
    #[cfg(feature = "gpu")]
    context: Option<std::sync::Arc<crate::gpu::GpuContext>>,
}

impl Engine {
    #[cfg_attr(not(feature = "gpu"), allow(unused_variables))]
    fn new(backend: BackendKind, opts: &RunOptions) -> Result<Engine> {
        #[cfg(feature = "gpu")]
        if backend != BackendKind::Cpu {
            let context = match &opts.gpu_context {
                Some(c) => Ok(c.clone()),
                None => crate::gpu::GpuContext::new().map(std::sync::Arc::new),
            };
            return match context {
                Ok(c) => Ok(Engine { backend, fallback_note: String::new(), context: Some(c) }),
                Err(e) if backend == BackendKind::Auto => Ok(Engine {
                    backend: BackendKind::Cpu,
                    fallback_note: format!("auto: no usable GPU: {e}"),
                    context: None,
                }),
                Err(e) => Err(e),
            };
        }
        Ok(Engine {
            backend,
            fallback_note: String::new(),
            #[cfg(feature = "gpu")]
            context: None,
        })
    }

    fn configure(&self, builder: crate::sim::SimBuilder) -> crate::sim::SimBuilder {
        let builder = builder.backend(self.backend);
        #[cfg(feature = "gpu")]
        if let Some(c) = &self.context {
            return builder.gpu_context(c.clone());
        }
        builder
    }
}

/// Reduces a finished batch (whole gain sets of `reps` drones each, in order).
fn reduce(sim: &Sim, masses: &[f32], target: [f32; 3], reps: usize) -> Vec<GainSetStats> {
    let n = sim.drones();
    let m = sim.metrics();
    let pos = &sim.state().pos;
    let status = sim.status_codes();
    (0..n / reps)
        .into_par_iter()
        .map(|s| {
            let (mut crashed, mut diverged) = (0, 0);
            let mut cols: [Vec<f64>; METRICS] = Default::default();
            for i in s * reps..(s + 1) * reps {
                match Status::from_code(status[i]) {
                    Status::Crashed => crashed += 1,
                    Status::Diverged => diverged += 1,
                    _ => {
                        let t = m.active_time[0][i] as f64;
                        let per_t = |x: f32| if t > 0.0 { x as f64 / t } else { 0.0 };
                        let e = (0..3).map(|k| (pos[k][i] as f64 - target[k] as f64).powi(2)).sum::<f64>().sqrt();
                        let hover = (masses[i % masses.len()] as f64 * GRAVITY).powi(2) / 4.0;
                        for (col, metric) in cols.iter_mut().zip(Metric::ALL) {
                            col.push(match metric {
                                Metric::RmsError => per_t(m.err_sq_int[0][i]).sqrt(),
                                Metric::Ise => m.err_sq_int[0][i] as f64,
                                Metric::MaxError => m.err_max[0][i] as f64,
                                Metric::FinalError => e,
                                Metric::SettleTime => m.settle_time[0][i] as f64,
                                Metric::Effort => per_t(m.effort[0][i]) / hover,
                                Metric::Saturation => per_t(m.sat_time[0][i]),
                            });
                        }
                    }
                }
            }
            GainSetStats { drones: reps as u32, crashed, diverged, metrics: cols.map(|mut c| Summary::of(&mut c)) }
        })
        .collect()
}
