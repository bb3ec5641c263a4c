//! Monte-Carlo gain sweeps: which gains fly this drone best across the spread of real
//! drones and disturbances it will meet?
//!
//! A [`SweepSpec`] (TOML, validated; [`BUILTIN_SPEC`] is the default) names the gains to
//! sweep (grid, uniform random, Latin hypercube or Sobol samples; see [`GainName`]), the
//! Monte-Carlo repetitions per gain set and the per-drone spread of parameters, start and
//! wind, the task, the horizon and the cost. [`run`] flies gain sets × repetitions in
//! batches of at most [`RunOptions::max_batch`] drones on a backend and reduces each
//! gain set's per-drone metrics ([`GainSetStats`]); [`output::write`] writes
//! `gain_sets.csv`, `summary.json` and PNG heat maps; [`merge::merge`] combines the
//! folders of the shards `i/n` of one sweep into exactly what one run writes.
//!
//! ```
//! use quadbatch::sweep::{self, RunOptions, SweepSpec};
//! use std::sync::atomic::AtomicBool;
//! let spec = SweepSpec::from_toml(r#"
//!     [sim]
//!     duration = 1.0
//!     [sweep]
//!     repetitions = 2
//!     [sweep.gains.kp_pos_z]
//!     values = [4.0, 8.0]
//! "#, "<doc>".as_ref())?;
//! let out = sweep::run(&spec, &RunOptions::default(), &AtomicBool::new(false), |_| {})?;
//! assert_eq!(out.rows.len(), 2);
//! assert!(out.rows.iter().all(|r| r.stats.failure_rate() == 0.0));
//! # Ok::<(), quadbatch::Error>(())
//! ```

pub mod checkpoint;
mod defaults;
mod fly;
mod font;
mod gains;
pub mod heatmap;
pub mod merge;
pub mod output;
mod run;
pub mod sample;
mod spec;
mod spread;
mod stats;
mod validate;

pub use font::Canvas;
pub use gains::{GainFamily, GainGroup, GainName, GainSet, LqrWeights};
pub use run::{
    run, run_resumable, GainSetResult, Progress, RunInfo, RunOptions, Shard, SweepOutcome, DEFAULT_MAX_BATCH,
};
pub use sample::{gain_sets, GainSets};
pub use spec::{
    CostSpec, Dimension, DisturbanceSpec, GainRange, Method, OutputSpec, RandomizeSpec, Scale, SimSettings, Statistic,
    SweepSpec, SweepTable, TaskKind, TaskSpec, BUILTIN_SPEC, MAX_GAIN_SETS,
};
pub use stats::{ranks, GainSetStats, Metric, Summary, METRICS};
