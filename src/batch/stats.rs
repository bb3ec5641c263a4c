//! Order statistics of per-drone quantities, shared by the run summary and the sweep.

/// Nearest-rank percentile of `sorted` (ascending): the smallest value with at least a
/// fraction `q` of the values at or below it, so `q = 1` gives the maximum and `q <= 0`
/// the minimum. `NaN` when `sorted` is empty.
pub(crate) fn percentile(sorted: &[f64], q: f64) -> f64 {
    match sorted.len() {
        0 => f64::NAN,
        n => sorted[((q * n as f64).ceil() as usize).clamp(1, n) - 1],
    }
}

#[cfg(test)]
mod tests {
    use super::percentile;

    #[test]
    fn nearest_rank_and_nan_on_empty_input() {
        let v: Vec<f64> = (1..=10).map(f64::from).collect();
        assert_eq!(
            [0.0, 0.05, 0.1, 0.11, 0.5, 0.9, 0.99, 1.0].map(|q| percentile(&v, q)),
            [1.0, 1.0, 1.0, 2.0, 5.0, 9.0, 10.0, 10.0]
        );
        assert_eq!(percentile(&[7.0], 0.5), 7.0);
        assert!(percentile(&[], 0.5).is_nan());
    }
}
