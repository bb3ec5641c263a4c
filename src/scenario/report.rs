//! The [`RunSummary`] of a finished scenario run: one summary, generic over the vehicle,
//! built from what every vehicle has (metrics, status and final position error per
//! drone).

use crate::batch::stats::percentile;
use crate::batch::Status;
use crate::sim::{Sim, Vehicle};
use serde::{Deserialize, Deserializer, Serialize};
use std::path::PathBuf;

/// What `quadbatch run` reports. The error and settle-time statistics are over the drones
/// that did not crash or diverge; they are `NaN` (`null` in JSON) when every drone failed.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RunSummary {
    /// Scenario file, or `<built-in>`.
    pub scenario: PathBuf,
    /// Backend that ran it and why.
    pub backend: String,
    /// Number of drones.
    pub drones: usize,
    /// Physics steps.
    pub steps: u64,
    /// Simulated time (s).
    pub sim_time_s: f64,
    /// Integrator name.
    pub integrator: String,
    /// Drones running at the end within the settle band of their target.
    pub converged: usize,
    /// Drones flagged diverged.
    pub diverged: usize,
    /// Drones flagged crashed.
    pub crashed: usize,
    /// Per-drone RMS position error over the run (m): mean.
    #[serde(deserialize_with = "f64_or_nan")]
    pub rms_position_error_m: f64,
    /// Per-drone RMS position error: 50th, 90th, 99th percentile and maximum (m).
    pub rms_position_error_percentiles_m: Percentiles,
    /// Final position error: 50th, 90th, 99th percentile and maximum (m).
    pub final_position_error_percentiles_m: Percentiles,
    /// Settle time: 50th, 90th, 99th percentile and maximum (s).
    pub settle_time_percentiles_s: Percentiles,
    /// Wall-clock time of the stepping (s), excluding setup.
    pub wall_s: f64,
    /// Drone-steps per second of wall-clock time.
    pub drone_steps_per_s: f64,
}

/// Order statistics of a per-drone quantity (nearest rank).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Percentiles {
    /// Median.
    #[serde(deserialize_with = "f64_or_nan")]
    pub p50: f64,
    /// 90th percentile.
    #[serde(deserialize_with = "f64_or_nan")]
    pub p90: f64,
    /// 99th percentile.
    #[serde(deserialize_with = "f64_or_nan")]
    pub p99: f64,
    /// Maximum.
    #[serde(deserialize_with = "f64_or_nan")]
    pub max: f64,
}

impl Percentiles {
    /// Nearest-rank percentiles of `values`; all `NaN` when `values` is empty.
    pub fn of(mut values: Vec<f64>) -> Self {
        values.sort_by(f64::total_cmp);
        let at = |q: f64| percentile(&values, q);
        Percentiles { p50: at(0.5), p90: at(0.9), p99: at(0.99), max: at(1.0) }
    }
}

/// Reads a number written by `serde_json`, which writes `NaN` as `null`, back as `NaN`.
fn f64_or_nan<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::NAN))
}

/// Euclidean distance between drone `i`'s position and `target` (in the vehicle's
/// position dimensions).
fn distance<V: Vehicle>(state: &V::State, target: &[f32; 3], i: usize) -> f64 {
    (0..V::DIMS).map(|axis| (V::position(state, axis)[i] as f64 - target[axis] as f64).powi(2)).sum::<f64>().sqrt()
}

impl RunSummary {
    /// Summarizes a finished run of either vehicle (a [`Sim`](crate::Sim) or a
    /// [`PlanarSim`](crate::PlanarSim)): errors against each drone's setpoint or
    /// trajectory, in the plane for the planar drone.
    pub fn new<V: Vehicle>(scenario: PathBuf, sim: &Sim<V>, wall_s: f64) -> Self {
        let n = sim.drones();
        let metrics = sim.metrics();
        let config = sim.config();
        let band = config.settle_band as f64;
        let mut rms = Vec::with_capacity(n);
        let mut fin = Vec::with_capacity(n);
        let mut settle = Vec::with_capacity(n);
        let (mut converged, mut diverged, mut crashed) = (0, 0, 0);
        for i in 0..n {
            match sim.status(i) {
                Status::Diverged => diverged += 1,
                Status::Crashed => crashed += 1,
                _ => {
                    let e = distance::<V>(sim.state(), &sim.batch().target_position(i), i);
                    if e < band {
                        converged += 1;
                    }
                    rms.push(metrics.rms_error(i) as f64);
                    fin.push(e);
                    settle.push(metrics.settle_time[0][i] as f64);
                }
            }
        }
        let mean = if rms.is_empty() { f64::NAN } else { rms.iter().sum::<f64>() / rms.len() as f64 };
        let steps = sim.steps_taken();
        RunSummary {
            scenario,
            backend: sim.backend_note().to_string(),
            drones: n,
            steps,
            sim_time_s: sim.time(),
            integrator: config.integrator.name().to_string(),
            converged,
            diverged,
            crashed,
            rms_position_error_m: mean,
            rms_position_error_percentiles_m: Percentiles::of(rms),
            final_position_error_percentiles_m: Percentiles::of(fin),
            settle_time_percentiles_s: Percentiles::of(settle),
            wall_s,
            drone_steps_per_s: n as f64 * steps as f64 / wall_s.max(1e-12),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn percentiles_are_nearest_rank_and_nan_when_empty() {
        let p = Percentiles::of((1..=200).rev().map(f64::from).collect());
        assert_eq!((p.p50, p.p90, p.p99, p.max), (100.0, 180.0, 198.0, 200.0));
        let empty = Percentiles::of(Vec::new());
        assert!([empty.p50, empty.p90, empty.p99, empty.max].iter().all(|x| x.is_nan()), "{empty:?}");
        // `serde_json` writes NaN as null; it reads back as NaN.
        let json = serde_json::to_string(&empty).unwrap();
        assert_eq!(json, r#"{"p50":null,"p90":null,"p99":null,"max":null}"#);
        let back: Percentiles = serde_json::from_str(&json).unwrap();
        assert!(back.p50.is_nan() && back.max.is_nan());
    }
}
