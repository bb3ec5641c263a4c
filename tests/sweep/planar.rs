//! Planar-drone sweeps: determinism and spread, unstable gains, gusts.

use crate::common::sweep::*;
use quadbatch::sweep::{self, Metric, SweepSpec};
use std::path::Path;

#[test]
fn planar_sweep_is_deterministic_and_spread() {
    let s = spec(PLANAR);
    let one = assert_deterministic(&s, 15);
    assert!(one.starts_with("index,kp_pos,kd_pos_y,kd_att,drones"), "{}", &one[..60]);
    let out = run(&s);
    assert_eq!(out.rows.len(), 20);
    assert!(out.info.backend_note.contains("planar"), "{}", out.info.backend_note);
    for r in &out.rows {
        let rms = r.stats.metric(Metric::RmsError);
        assert_eq!(r.stats.failure_rate(), 0.0, "{:?}", r);
        assert!(rms.max > rms.p50, "the 5 drones of a gain set differ: {rms:?}");
        // The 0.58 m step from a start spread by ±0.3 m: the RMS error over 2 s is a
        // sizeable fraction of the step, and the effort is about hover's.
        assert!((0.05..0.6).contains(&rms.mean), "{rms:?}");
        let effort = r.stats.metric(Metric::Effort).mean;
        assert!((0.9..1.5).contains(&effort), "effort relative to hover {effort}");
    }
    let mut other = s.clone();
    other.seed = 14;
    assert_ne!(one, csv(&other, &run(&other).rows));
}

/// The planar altitude loop with rotor lag τ: `τ y⁽³⁾ + ÿ + (kd + c/m) ẏ + kp y = 0`
/// (c/m ≈ 0.2 1/s: the preset's drag along the thrust axis) is stable iff
/// `kd + c/m > τ kp` (Routh–Hurwitz). With τ = 0.05 s and kp ≥ 25, `kd_pos_y = 0`
/// violates it (the oscillation grows like `e^{(τ kp − c/m) t / 2}`, ≥ e^5 in 10 s) and
/// must crash into the ground (y = 0); kd ≥ 4 satisfies it.
#[test]
fn unstable_planar_altitude_gains_crash_and_rank_last() {
    let s = spec(
        r#"
        [vehicle]
        kind = "planar"
        tau_up = 0.05
        tau_down = 0.05
        [sim]
        duration = 10.0
        [sweep]
        repetitions = 4
        [sweep.gains.kp_pos_y]
        values = [25.0, 36.0]
        [sweep.gains.kd_pos_y]
        values = [0.0, 4.0, 8.0]
        [task]
        start = [0.0, 1.0, 0.0]
        target = [0.0, 1.3, 0.0]
        [randomize]
        position = [0.1, 0.1, 0.0]
        "#,
    );
    let out = run(&s);
    let ranks = sweep::ranks(&out.rows.iter().map(|r| r.cost).collect::<Vec<_>>());
    for (r, rank) in out.rows.iter().zip(ranks) {
        let (kp, kd) = (r.gains[0], r.gains[1]);
        println!("kp {kp} kd {kd}: {:?} cost {} rank {rank}", (r.stats.crashed, r.stats.diverged), r.cost);
        if kd == 0.0 {
            assert_eq!(r.stats.crashed, 4, "kp {kp}, kd 0 must crash: {:?}", r.stats);
            assert!(r.cost.is_infinite());
            assert!(rank > 4, "kp {kp}, kd 0 ranked {rank} of 6");
        } else {
            assert_eq!(r.stats.failure_rate(), 0.0, "kp {kp}, kd {kd} is stable: {:?}", r.stats);
            assert!(r.cost < 0.2, "kp {kp}, kd {kd}: cost {}", r.cost);
        }
    }
}

/// Random gusts on the planar drone: the planar batch supports them, so the sweep flies
/// them.
#[test]
fn planar_gusts_are_flown_or_rejected_by_key() {
    let text = format!("{PLANAR_BASE}[disturbance]\ngust_std = [0.003, 0.003, 0.0]\ngust_tau = 0.5\n");
    let spec = SweepSpec::from_toml(&text, Path::new("gusty.toml")).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(run(&spec).rows.len(), 1);
}
