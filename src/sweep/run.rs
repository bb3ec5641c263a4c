//! Running a sweep: gain sets × repetitions laid out as batches of at most `max_batch`
//! drones, flown on a backend, each batch reduced per gain set before the next is built,
//! so host memory is bounded by the batch size whatever the sweep's size.
//!
//! Drone `r` of gain set `g` has the global index `j = g · R + r` (`R` repetitions). Its
//! gusts and impulses are keyed by `j` (the batch's `drone_id_offset` is the global index
//! of its first drone), and its spread of parameters and start by `r` (common random
//! numbers, the default) or by `j`: nothing depends on how the sweep is cut into batches
//! or shards.

use super::fly::{Engine, Plan};
use super::sample::{derived_seed, gain_sets, SALT_SPREAD};
use super::spec::SweepSpec;
use super::spread::Spread;
use super::stats::GainSetStats;
use crate::error::{Error, Result};
use crate::planar::PlanarPreset;
use crate::scenario::VehicleKind;
use crate::sim::BackendKind;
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
    /// Where the gain sets were reduced: `device` (the GPU backend, in `f32` on the
    /// device), `host` (the CPU backend, or gain sets the device reduction cannot take,
    /// e.g. more than 256 repetitions), `device+host` if the batches differed, empty
    /// before the first batch (and in summaries written before this field existed).
    #[serde(default)]
    pub reduction: String,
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
    let vehicle = spec.vehicle_kind();
    #[cfg(feature = "gpu")]
    let engine = Engine::new(backend, opts.gpu_context.clone())?;
    #[cfg(not(feature = "gpu"))]
    let engine = Engine::new(backend)?;

    let planar = match vehicle {
        VehicleKind::Planar => spec.planar_params()?,
        VehicleKind::Quadrotor => PlanarPreset::Crazyflie.params(),
    };
    let plan = Plan {
        spec,
        sets: &sets,
        spread: Spread::new(spec, planar, spec.start()?, derived_seed(spec.seed, SALT_SPREAD)),
        config: spec.config(),
        trajectory: spec.trajectory()?,
        setpoint: spec.setpoint()?,
        reps,
        steps,
        steps_per_call: opts.steps_per_call,
    };

    let mut info = RunInfo {
        backend: String::new(),
        backend_note: engine.fallback_note.clone(),
        reduction: String::new(),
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
        let n = (g1 - g0) * reps;
        let (drones_before, steps_before) = (info.drones, info.drone_steps);
        let flown = plan.fly(&engine, g0, g1, |done| {
            progress(&Progress {
                drones_done: drones_before,
                drones_total,
                drone_steps_done: steps_before + done * n,
                drone_steps_total: drones_total * steps,
                elapsed_s: start.elapsed().as_secs_f64(),
            })
        })?;
        if info.backend.is_empty() {
            info.backend = flown.backend.0.clone();
            info.backend_note = join_notes(&flown.backend.1, &engine.fallback_note);
        }
        info.stepping_s += flown.stepping_s;
        let reduction = flown.reduction.name();
        if info.reduction.is_empty() {
            info.reduction = reduction.to_string();
        } else if !info.reduction.split('+').any(|r| r == reduction) {
            info.reduction = "device+host".to_string();
        }
        for (s, st) in flown.stats.into_iter().enumerate() {
            let g = g0 + s as u64;
            let cost = st.cost(&spec.cost);
            rows.push(GainSetResult { index: g, gains: sets.row(g as usize).to_vec(), stats: st, cost });
        }
        info.batches += 1;
        info.drones += n;
        info.drone_steps += n * steps;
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
        info.backend = engine.backend().name().to_string();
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
