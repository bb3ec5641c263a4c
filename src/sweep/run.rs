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
use crate::memory;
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
    /// What the run changed on its own and why: a batch shrunk to fit the memory there
    /// is, the rest of a sweep finished on the CPU after a GPU fault, a resumed run.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub notes: Vec<String>,
    /// The error that stopped the run early (a GPU fault with `--backend gpu`); the
    /// batches before it are in the results, which are marked partial.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub stopped_by: Option<String>,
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
    progress: impl FnMut(&Progress),
) -> Result<SweepOutcome> {
    run_resumable(spec, opts, stop, None, progress, |_| Ok(()))
}

/// Fraction of the available host memory a sweep's batch may take.
const MEMORY_SHARE: f64 = 0.8;

/// A GPU fault: the device was lost or rejected work (its errors are
/// [`Error::Backend`] with backend `gpu`).
fn is_device_fault(e: &Error) -> bool {
    matches!(e, Error::Backend { backend, .. } if backend == "gpu")
}

/// [`run`], continuing from `resume` (the outcome of an interrupted run of the same spec
/// and shard: its rows are kept and the run goes on after them) and calling
/// `after_batch` with the results so far after every batch (e.g. to write a checkpoint).
///
/// Batches are shrunk to what fits in the host memory available (said in
/// [`RunInfo::notes`]). A GPU fault in a batch (device lost, validation error) keeps the
/// batches before it: with `auto` the rest of the sweep runs on the CPU (a note says
/// so); with `gpu` the run stops there, marked partial, the error in
/// [`RunInfo::stopped_by`].
pub fn run_resumable(
    spec: &SweepSpec,
    opts: &RunOptions,
    stop: &AtomicBool,
    resume: Option<SweepOutcome>,
    mut progress: impl FnMut(&Progress),
    mut after_batch: impl FnMut(&SweepOutcome) -> Result<()>,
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
    let backend = opts.backend.unwrap_or(spec.backend);
    let vehicle = spec.vehicle_kind();
    let footprint = vehicle.footprint(spec.family() == super::GainFamily::Lqr);
    let mut notes = Vec::new();
    let mut max_batch = opts.max_batch;
    if let Some(avail) = memory::available_bytes() {
        let budget = (avail as f64 * MEMORY_SHARE) as u64;
        let fits = footprint.drones_fitting(budget);
        if fits < reps {
            return Err(Error::OutOfMemory {
                request: format!("one gain set of the sweep (sweep.repetitions = {reps} drones)"),
                resource: "host memory".into(),
                need_bytes: footprint.bytes(reps),
                available_bytes: budget,
                hint: format!(
                    "{} bytes per drone; {:.0} % of the {} available may be used: at most {fits} drones",
                    footprint.per_drone(),
                    100.0 * MEMORY_SHARE,
                    memory::human(avail)
                ),
            });
        }
        // No batch needs more than this shard's drones.
        let needed = ((hi - lo) * reps).max(reps);
        if (max_batch as u64).min(needed) > fits {
            let shrunk = (fits / reps * reps) as usize;
            notes.push(format!(
                "batch shrunk from {max_batch} to {shrunk} drones to fit {:.0} % of the {} of host memory available ({} bytes per drone)",
                100.0 * MEMORY_SHARE,
                memory::human(avail),
                footprint.per_drone()
            ));
            max_batch = shrunk;
        }
    }
    let sets_per_batch = (max_batch as u64 / reps).max(1);
    #[cfg(feature = "gpu")]
    let mut engine = Engine::new(backend, opts.gpu_context.clone())?;
    #[cfg(not(feature = "gpu"))]
    let mut engine = Engine::new(backend)?;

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

    let fresh = RunInfo {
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
        max_batch,
        wall_s: 0.0,
        stepping_s: 0.0,
        drone_steps_per_s: 0.0,
        notes: Vec::new(),
        stopped_by: None,
    };
    let (mut out, wall_before) = match resume {
        None => (SweepOutcome { rows: Vec::new(), info: fresh }, 0.0),
        Some(prev) => {
            check_resumable(&prev, &fresh)?;
            let wall = prev.info.wall_s;
            let mut out = prev;
            out.info.partial = false;
            out.info.stopped_by = None;
            out.info.max_batch = max_batch;
            out.info.notes.push(format!("resumed after {} of {} gain sets", out.info.gain_sets_done, hi - lo));
            (out, wall)
        }
    };
    out.info.notes.extend(notes);
    let more = ((hi - lo) as usize).saturating_sub(out.rows.len());
    memory::try_reserve("the sweep's per-gain-set results", &mut out.rows, more)?;
    let drones_total = (hi - lo) * reps;
    let mut g0 = lo + out.info.gain_sets_done;
    while g0 < hi {
        if stop.load(Ordering::Relaxed) {
            out.info.partial = true;
            break;
        }
        let g1 = (g0 + sets_per_batch).min(hi);
        let n = (g1 - g0) * reps;
        let info = &mut out.info;
        let (drones_before, steps_before) = (info.drones, info.drone_steps);
        let flown = plan.fly(&engine, g0, g1, |done| {
            progress(&Progress {
                drones_done: drones_before,
                drones_total,
                drone_steps_done: steps_before + done * n,
                drone_steps_total: drones_total * steps,
                elapsed_s: start.elapsed().as_secs_f64(),
            })
        });
        let flown = match flown {
            Ok(f) => f,
            Err(e) if is_device_fault(&e) && engine.backend() != BackendKind::Cpu => {
                if backend == BackendKind::Auto {
                    info.notes.push(format!(
                        "GPU fault in the batch of gain sets [{g0}, {g1}): {e}; that batch and the rest ran on the CPU"
                    ));
                    #[cfg(feature = "gpu")]
                    {
                        engine = Engine::new(BackendKind::Cpu, None)?;
                    }
                    #[cfg(not(feature = "gpu"))]
                    {
                        engine = Engine::new(BackendKind::Cpu)?;
                    }
                    continue;
                }
                info.partial = true;
                info.stopped_by = Some(format!("GPU fault in the batch of gain sets [{g0}, {g1}): {e}"));
                break;
            }
            Err(e) => return Err(e),
        };
        // The batch's own `auto` fell back to the CPU: the device failed while it was
        // being built (e.g. lost). The rest runs on the CPU without retrying it.
        #[cfg(feature = "gpu")]
        if engine.backend() == BackendKind::Auto && flown.backend.0 == BackendKind::Cpu.name() {
            info.notes.push(format!(
                "GPU fault in the batch of gain sets [{g0}, {g1}): {}; that batch and the rest ran on the CPU",
                flown.backend.1
            ));
            engine = Engine::new(BackendKind::Cpu, None)?;
        }
        if info.backend.is_empty() {
            info.backend = flown.backend.0.clone();
            info.backend_note = join_notes(&flown.backend.1, &engine.fallback_note);
        } else if !info.backend.split('+').any(|b| b == flown.backend.0) {
            info.backend = format!("{}+{}", info.backend, flown.backend.0);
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
            out.rows.push(GainSetResult { index: g, gains: sets.row(g as usize).to_vec(), stats: st, cost });
        }
        info.batches += 1;
        info.drones += n;
        info.drone_steps += n * steps;
        info.gain_sets_done += g1 - g0;
        g0 = g1;
        info.wall_s = wall_before + start.elapsed().as_secs_f64();
        info.drone_steps_per_s = info.drone_steps as f64 / info.wall_s.max(1e-9);
        progress(&Progress {
            drones_done: info.drones,
            drones_total,
            drone_steps_done: info.drone_steps,
            drone_steps_total: drones_total * steps,
            elapsed_s: start.elapsed().as_secs_f64(),
        });
        after_batch(&out)?;
    }
    let info = &mut out.info;
    if info.backend.is_empty() {
        info.backend = engine.backend().name().to_string();
    }
    info.wall_s = wall_before + start.elapsed().as_secs_f64();
    info.drone_steps_per_s = info.drone_steps as f64 / info.wall_s.max(1e-9);
    Ok(out)
}

/// Checks that `prev` is an interrupted run of the sweep `fresh` describes.
fn check_resumable(prev: &SweepOutcome, fresh: &RunInfo) -> Result<()> {
    let p = &prev.info;
    let bad =
        |what: String| Error::invalid("resume", what, "the checkpoint of an interrupted run of this sweep and shard");
    if p.shard != fresh.shard || p.gain_set_range != fresh.gain_set_range || p.gain_sets_total != fresh.gain_sets_total
    {
        return Err(bad(format!("shard {} of {} gain sets", p.shard, p.gain_sets_total)));
    }
    if p.repetitions != fresh.repetitions || p.steps != fresh.steps {
        return Err(bad(format!("{} repetitions × {} steps", p.repetitions, p.steps)));
    }
    let [lo, _] = fresh.gain_set_range;
    let contiguous = prev.rows.iter().enumerate().all(|(k, r)| r.index == lo + k as u64);
    if !contiguous || prev.rows.len() as u64 != p.gain_sets_done {
        return Err(bad(format!("{} rows for {} gain sets done", prev.rows.len(), p.gain_sets_done)));
    }
    Ok(())
}

fn join_notes(a: &str, b: &str) -> String {
    if b.is_empty() || a.contains(b) {
        a.to_string()
    } else {
        format!("{a} ({b})")
    }
}
