//! Hand-checkable rankings: unstable gains crash and rank last, critical damping wins,
//! the figure-8 sweep ranks as linear theory predicts, and the LQR position weight.

use crate::common::sweep::*;
use quadbatch::sweep::{self, GainSetResult, Metric, RunOptions};
use std::sync::atomic::AtomicBool;

/// The altitude loop with rotor lag τ (no drag): `z⁽³⁾τ + z̈ + kd ż + kp z = 0`, whose
/// Routh–Hurwitz condition is `kd > τ kp`. `kd_pos_z = 0` lacks the `s` term and is
/// unstable for every `kp > 0`: its oscillation grows like `e^{τ kp t / 2}` until the
/// drone hits the ground. The other gains here satisfy `kd ≥ 4 > τ kp = 1.8`.
#[test]
fn unstable_altitude_gains_crash_and_rank_last() {
    let s = spec(
        r#"
        seed = 5
        [vehicle]
        drag = [0.0, 0.0, 0.0]
        tau_up = 0.05
        tau_down = 0.05
        [sim]
        duration = 10.0
        [sweep]
        repetitions = 4
        [sweep.gains.kp_pos_z]
        values = [16.0, 25.0, 36.0]
        [sweep.gains.kd_pos_z]
        values = [0.0, 4.0, 8.0, 12.0]
        [task]
        start = [0.0, 0.0, 1.0]
        target = [0.0, 0.0, 1.3]
        [randomize]
        position = [0.1, 0.1, 0.1]
    "#,
    );
    let out = run(&s);
    let ranks = sweep::ranks(&out.rows.iter().map(|r| r.cost).collect::<Vec<_>>());
    for (r, rank) in out.rows.iter().zip(ranks) {
        let (kp, kd) = (r.gains[0], r.gains[1]);
        if kd == 0.0 {
            assert_eq!(r.stats.crashed, 4, "kp {kp}, kd 0 must crash: {:?}", r.stats);
            assert!(r.cost.is_infinite());
            assert!(rank > 9, "kp {kp}, kd 0 ranked {rank} of 12");
        } else {
            assert_eq!(r.stats.failure_rate(), 0.0, "kp {kp}, kd {kd} is stable: {:?}", r.stats);
            assert!(r.cost < 0.2, "kp {kp}, kd {kd}: cost {}", r.cost);
        }
    }
}

/// For `z̈ + kd ż + kp z = 0` from `z(0) = Δ, ż(0) = 0` (ω² = kp, ζ = kd / 2ω), by the
/// Lyapunov equation: `∫z² dt = Δ²(1 + 4ζ²)/(4ζω)` and `∫z̈² dt = Δ² ω³/(4ζ)`. The cost
/// `J = ∫z² + c ∫z̈²` has `dJ/dζ = 0` at `ζ² = (1 + c ω⁴)/4`: with `c = 3/kp²` its
/// optimum is exactly critical damping, `kd = 2√kp`. In the sweep, `∫z² = ise` and
/// `∫z̈² = g² T (effort − 1)` (effort relative to hover over the horizon `T`, thrust
/// `m(g + z̈)`, `∫z̈ dt = 0`), so `cost.ise = 1`, `cost.effort = c g² T` rank by `J`.
/// Rotor lag and drag are off so that the loop is that second-order system.
#[test]
fn best_kd_at_fixed_kp_is_critically_damped() {
    for kp in [9.0f64, 16.0, 25.0] {
        let duration = 8.0;
        let c = 3.0 / (kp * kp);
        let s = spec(&format!(
            r#"
            [vehicle]
            tau_up = 0.0
            tau_down = 0.0
            drag = [0.0, 0.0, 0.0]
            [sim]
            duration = {duration}
            ground = false
            [sweep]
            repetitions = 4
            [sweep.gains.kp_pos_z]
            values = [{kp}]
            [sweep.gains.kd_pos_z]
            min = 2.0
            max = 14.0
            steps = 13
            [task]
            start = [0.0, 0.0, 0.1]
            target = [0.0, 0.0, 0.4]
            [randomize]
            position = [0.0, 0.0, 0.1]
            [cost]
            rms_error = 0.0
            ise = 1.0
            effort = {}
            "#,
            c * 9.81 * 9.81 * duration
        ));
        let out = run(&s);
        let best = out.rows.iter().min_by(|a, b| a.cost.total_cmp(&b.cost)).unwrap();
        let critical = 2.0 * kp.sqrt();
        let kd = best.gains[1] as f64;
        assert!((kd - critical).abs() <= 1.0, "kp {kp}: best kd {kd}, critical {critical} (grid step 1)");
        // And the cost really has a minimum there: clearly worse 3 grid steps away.
        let cost_at = |kd: f64| out.rows.iter().find(|r| r.gains[1] as f64 == kd).unwrap().cost;
        assert!(cost_at(critical - 3.0) > best.cost && cost_at(critical + 3.0) > best.cost);
    }
}

/// Without feed-forward, each axis of the PD position loop tracks a sinusoid of
/// amplitude `A` and frequency `ω` with the error `A ω² / |kp − ω² + i kd ω|` (the
/// transfer function `s² / (s² + kd s + kp)` from reference to error); the figure-8 is
/// `x = sin φ`, `y = 0.25 sin 2φ` with `φ̇ = 2π/5 s` at full speed, RMS = amplitude/√2.
/// The one-lap flight is all ramps (speed up, then down, then held), which scales every
/// gain set's error by about the same factor (measured 0.55–0.58). So, with feed-forward
/// off, the sweep must rank the gain sets exactly in the order of this formula, with
/// measured/predicted ratios within 15 % of each other; and the flatness feed-forward
/// must beat "off" by at least the margin tests/trajectory.rs shows for the preset's
/// gains (full < ¼ of off) on every gain set, the best full-feed-forward gain set
/// tracking to under 1 cm RMS (measured 3.2 mm).
#[test]
fn figure8_sweep_ranks_by_tracking_error_and_feedforward_wins() {
    let off = run(&figure8_sweep("off"));
    let full = run(&figure8_sweep("full"));
    let w = std::f64::consts::TAU / 5.0;
    let predicted = |kp: f64, kd: f64| {
        let axis = |a: f64, w: f64| a * w * w / ((kp - w * w).powi(2) + (kd * w).powi(2)).sqrt();
        ((axis(1.0, w).powi(2) + axis(0.25, 2.0 * w).powi(2)) / 2.0).sqrt()
    };
    let mut ratios = Vec::new();
    for (o, f) in off.rows.iter().zip(&full.rows) {
        let (kp, kd) = (o.gains[0] as f64, o.gains[1] as f64);
        let (eo, ef) = (o.stats.metric(Metric::RmsError).mean, f.stats.metric(Metric::RmsError).mean);
        println!("kp {kp} kd {kd}: off {eo:.4} (predicted {:.4} at full speed), full {ef:.4}", predicted(kp, kd));
        assert_eq!(o.stats.failure_rate() + f.stats.failure_rate(), 0.0, "kp {kp} kd {kd}");
        assert!(ef < 0.25 * eo, "kp {kp} kd {kd}: full feed-forward {ef} vs off {eo}");
        ratios.push(eo / predicted(kp, kd));
    }
    let (lo, hi) = ratios.iter().fold((f64::INFINITY, 0.0f64), |(l, h), &r| (l.min(r), h.max(r)));
    assert!(hi < 1.15 * lo && hi < 1.0, "measured / predicted off errors: {ratios:?}");
    let order = |key: &dyn Fn(&GainSetResult) -> f64| {
        let mut idx: Vec<usize> = (0..off.rows.len()).collect();
        idx.sort_by(|&a, &b| key(&off.rows[a]).total_cmp(&key(&off.rows[b])));
        idx
    };
    assert_eq!(
        order(&|r| r.cost),
        order(&|r| predicted(r.gains[0] as f64, r.gains[1] as f64)),
        "feed-forward off: the sweep ranks as linear theory predicts"
    );
    let best = full.rows.iter().min_by(|a, b| a.cost.total_cmp(&b.cost)).unwrap();
    assert!(best.cost < 0.01, "best full feed-forward gain set: {:?} RMS {}", best.gains, best.cost);

    // With gusts and independent drones, the trajectory sweep is deterministic too.
    let mut gusty = figure8_sweep("full");
    gusty.randomize.common = false;
    gusty.disturbance.gust_std = [0.003, 0.003, 0.002];
    gusty.disturbance.gust_tau = 0.5;
    gusty.sim.duration = 3.0;
    assert_deterministic(&gusty, 6);
}

/// For the double integrator `ẍ = u` with `Q = diag(q, q_v)`, `R = r`, LQR gives
/// `k_p = √(q/r)`, `k_d = √(q_v/r + 2 k_p)` (tests in src/control/lqr.rs): raising the
/// position weight raises the loop's natural frequency `k_p^{1/2} ∝ q^{1/4}`. The hover
/// linearization's translational loops are that chain behind the attitude loop, so a
/// larger `q_pos` must lower the RMS error and the settle time of a step.
#[test]
fn lqr_position_weight_speeds_up_the_step() {
    let s = lqr_step("[0.5, 2.0, 8.0, 32.0]");
    let out = run(&s);
    assert_eq!(out.info.backend, "cpu");
    for w in out.rows.windows(2) {
        let (a, b) = (&w[0].stats, &w[1].stats);
        let (ra, rb) = (a.metric(Metric::RmsError).mean, b.metric(Metric::RmsError).mean);
        let (sa, sb) = (a.metric(Metric::SettleTime).mean, b.metric(Metric::SettleTime).mean);
        println!(
            "q_pos {} -> {}: rms {ra:.4} -> {rb:.4}, settle {sa:.3} -> {sb:.3}, failed {} {}, sat {}",
            w[0].gains[0],
            w[1].gains[0],
            a.failure_rate(),
            b.failure_rate(),
            b.metric(Metric::Saturation).mean
        );
        assert_eq!(a.failure_rate() + b.failure_rate(), 0.0);
        assert!(rb < ra, "q_pos {} -> {}: rms {ra} -> {rb}", w[0].gains[0], w[1].gains[0]);
        assert!(sb < sa, "q_pos {} -> {}: settle {sa} -> {sb}", w[0].gains[0], w[1].gains[0]);
    }
    assert_deterministic(&s, 8);

    // q_pos = 0 leaves the positions (integrators) out of the cost: (A, Q) is not
    // detectable and the design fails, with an error naming the gain set and weight.
    let e = sweep::run(&lqr_step("[25.0, 0.0]"), &RunOptions::default(), &AtomicBool::new(false), |_| {})
        .unwrap_err()
        .to_string();
    assert!(e.contains("lqr") && e.contains("gain set 1") && e.contains("q_pos = 0"), "{e}");
}
