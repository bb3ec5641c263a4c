//! The cost that ranks gain sets, over the per-gain-set reduction of
//! [`crate::batch::reduce`] (re-exported here: `Metric`, `Summary`, `GainSetStats`).

use super::spec::{CostSpec, Statistic};
pub use crate::batch::reduce::{GainSetStats, Metric, Summary, METRICS};

impl Metric {
    /// This metric's weight in the cost.
    pub fn weight(self, c: &CostSpec) -> f64 {
        match self {
            Metric::RmsError => c.rms_error,
            Metric::Ise => c.ise,
            Metric::MaxError => c.max_error,
            Metric::FinalError => c.final_error,
            Metric::SettleTime => c.settle_time,
            Metric::Effort => c.effort,
            Metric::Saturation => c.saturation,
        }
    }
}

impl Summary {
    /// The statistic the cost uses.
    pub fn get(&self, s: Statistic) -> f64 {
        match s {
            Statistic::Mean => self.mean,
            Statistic::P50 => self.p50,
            Statistic::P90 => self.p90,
            Statistic::Max => self.max,
        }
    }
}

impl GainSetStats {
    /// The cost of this gain set under `c`: `inf` if every drone failed.
    pub fn cost(&self, c: &CostSpec) -> f64 {
        if self.survived() == 0 {
            return f64::INFINITY;
        }
        let mut cost = c.failure_rate * self.failure_rate();
        for (m, s) in Metric::ALL.iter().zip(&self.metrics) {
            let w = m.weight(c);
            if w != 0.0 {
                cost += w * s.get(c.statistic);
            }
        }
        cost
    }
}

/// Ranks (1 = best) of `costs`: by cost, ties by position.
pub fn ranks(costs: &[f64]) -> Vec<u32> {
    let mut order: Vec<usize> = (0..costs.len()).collect();
    order.sort_by(|&a, &b| costs[a].total_cmp(&costs[b]).then(a.cmp(&b)));
    let mut rank = vec![0; costs.len()];
    for (r, &i) in order.iter().enumerate() {
        rank[i] = r as u32 + 1;
    }
    rank
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nearest_rank_percentiles_and_cost() {
        let mut v: Vec<f64> = (1..=10).rev().map(|x| x as f64).collect();
        let s = Summary::of(&mut v);
        assert_eq!((s.mean, s.p50, s.p90, s.max), (5.5, 5.0, 9.0, 10.0));
        assert!(Summary::of(&mut []).mean.is_nan());
        let mut stats = GainSetStats { drones: 4, crashed: 1, diverged: 0, metrics: [s; METRICS] };
        let c = CostSpec::default();
        assert_eq!(stats.cost(&c), 5.5 + 10.0 * 0.25);
        stats.diverged = 3;
        assert_eq!(stats.cost(&c), f64::INFINITY);
        assert_eq!(ranks(&[3.0, f64::INFINITY, 1.0, 3.0]), vec![2, 4, 1, 3]);
    }
}
