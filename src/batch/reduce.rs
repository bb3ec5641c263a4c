//! The per-gain-set reduction of a finished batch: counts of crashed and diverged drones
//! and, over the drones that did not fail, mean / p50 / p90 / max of each [`Metric`].
//! A batch primitive: the sweep ranks gain sets with it, and the GPU backend has a device
//! twin (`shaders/reduce.wgsl`).

use super::{Metrics, Status};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// Number of [`Metric`]s.
pub const METRICS: usize = 7;

/// A per-drone quantity reduced over each gain set.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Metric {
    /// RMS position error over the flight, `sqrt(∫‖e‖²dt / T)` (m).
    RmsError,
    /// Integrated squared position error `∫‖e‖²dt` (m²·s).
    Ise,
    /// Largest position error (m).
    MaxError,
    /// Position error at the end of the horizon (m).
    FinalError,
    /// End of the last step outside the settle band (s).
    SettleTime,
    /// `∫ΣT_i² dt` divided by its value at hover thrust over the same time (1 = hover).
    Effort,
    /// Fraction of the flight during which a rotor command was clamped.
    Saturation,
}

impl Metric {
    /// Every metric, in CSV column order.
    pub const ALL: [Metric; METRICS] = [
        Metric::RmsError,
        Metric::Ise,
        Metric::MaxError,
        Metric::FinalError,
        Metric::SettleTime,
        Metric::Effort,
        Metric::Saturation,
    ];

    /// Column prefix and cost-weight name.
    pub fn name(self) -> &'static str {
        match self {
            Metric::RmsError => "rms_error",
            Metric::Ise => "ise",
            Metric::MaxError => "max_error",
            Metric::FinalError => "final_error",
            Metric::SettleTime => "settle_time",
            Metric::Effort => "effort",
            Metric::Saturation => "saturation",
        }
    }

    /// Unit, for tables.
    pub fn unit(self) -> &'static str {
        match self {
            Metric::RmsError | Metric::MaxError | Metric::FinalError => "m",
            Metric::Ise => "m²·s",
            Metric::SettleTime => "s",
            Metric::Effort | Metric::Saturation => "1",
        }
    }
}

/// Mean and order statistics of one metric over the drones of a gain set that did not
/// fail (all `NaN` when every drone failed).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    /// Mean.
    pub mean: f64,
    /// Median (nearest rank).
    pub p50: f64,
    /// 90th percentile (nearest rank).
    pub p90: f64,
    /// Maximum.
    pub max: f64,
}

impl Summary {
    /// Column suffixes, in CSV order.
    pub const FIELDS: [&'static str; 4] = ["mean", "p50", "p90", "max"];

    /// Summarizes `values` (sorted in place); `NaN`s if empty.
    pub fn of(values: &mut [f64]) -> Summary {
        if values.is_empty() {
            return Summary { mean: f64::NAN, p50: f64::NAN, p90: f64::NAN, max: f64::NAN };
        }
        values.sort_by(f64::total_cmp);
        let n = values.len();
        let at = |q: f64| super::stats::percentile(values, q);
        // Summed in sorted order: the same bits whatever produced the values.
        let mean = values.iter().sum::<f64>() / n as f64;
        Summary { mean, p50: at(0.5), p90: at(0.9), max: values[n - 1] }
    }

    /// The fields in [`Summary::FIELDS`] order.
    pub fn to_array(self) -> [f64; 4] {
        [self.mean, self.p50, self.p90, self.max]
    }

    /// Inverse of [`Summary::to_array`].
    pub fn from_array(a: [f64; 4]) -> Summary {
        Summary { mean: a[0], p50: a[1], p90: a[2], max: a[3] }
    }
}

/// Everything known about one gain set after its drones flew.
#[derive(Clone, Debug, PartialEq)]
pub struct GainSetStats {
    /// Drones flown.
    pub drones: u32,
    /// Drones flagged crashed (below the ground).
    pub crashed: u32,
    /// Drones flagged diverged (non-finite, too far, spinning too fast).
    pub diverged: u32,
    /// One summary per [`Metric::ALL`], over the drones that did not fail.
    pub metrics: [Summary; METRICS],
}

impl GainSetStats {
    /// Fraction of the drones that crashed or diverged.
    pub fn failure_rate(&self) -> f64 {
        if self.drones == 0 {
            0.0
        } else {
            (self.crashed + self.diverged) as f64 / self.drones as f64
        }
    }

    /// Drones that did not fail.
    pub fn survived(&self) -> u32 {
        self.drones - self.crashed - self.diverged
    }

    /// The summary of one metric.
    pub fn metric(&self, m: Metric) -> &Summary {
        &self.metrics[Metric::ALL.iter().position(|&x| x == m).unwrap_or(0)]
    }
}

/// `final_error(i)` is drone `i`'s position error at the end, `hover(i)` its `Σ T_i²` at
/// hover thrust. The GPU backend's twin is `shaders/reduce.wgsl`
/// ([`Sim::reduce_gain_sets_on_device`](crate::Sim::reduce_gain_sets_on_device)).
pub fn reduce_host(
    m: &Metrics,
    status: &[u32],
    reps: usize,
    final_error: impl Fn(usize) -> f64 + Sync,
    hover: impl Fn(usize) -> f64 + Sync,
) -> Vec<GainSetStats> {
    (0..status.len() / reps.max(1))
        .into_par_iter()
        .map(|s| {
            let (mut crashed, mut diverged) = (0, 0);
            let mut cols: [Vec<f64>; METRICS] = Default::default();
            for (i, &code) in status.iter().enumerate().skip(s * reps).take(reps) {
                match Status::from_code(code) {
                    Status::Crashed => crashed += 1,
                    Status::Diverged => diverged += 1,
                    _ => {
                        let t = m.active_time[0][i] as f64;
                        let per_t = |x: f32| if t > 0.0 { x as f64 / t } else { 0.0 };
                        for (col, metric) in cols.iter_mut().zip(Metric::ALL) {
                            col.push(match metric {
                                Metric::RmsError => per_t(m.err_sq_int[0][i]).sqrt(),
                                Metric::Ise => m.err_sq_int[0][i] as f64,
                                Metric::MaxError => m.err_max[0][i] as f64,
                                Metric::FinalError => final_error(i),
                                Metric::SettleTime => m.settle_time[0][i] as f64,
                                Metric::Effort => per_t(m.effort[0][i]) / hover(i),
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
