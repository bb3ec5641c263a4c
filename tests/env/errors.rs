//! Bad input: a typed error naming the field, or (NaN actions, as documented) that drone
//! terminated and the others unaffected.

use quadbatch::env::{EndReason, EnvConfig, VecEnv};
use quadbatch::Error;

fn message(e: Error) -> String {
    e.to_string()
}

#[test]
fn bad_input_gets_a_typed_error_naming_the_field() {
    let mut env = VecEnv::new(3, EnvConfig::default()).expect("env");
    match env.step(&[0.0; 11]) {
        Err(Error::Length { field, got: 11, expected: 12 }) => assert!(field.contains("actions"), "{field}"),
        other => panic!("wrong-length actions: {other:?}"),
    }
    match env.reset(None, Some(&[true; 2])) {
        Err(Error::Length { field, .. }) => assert!(field.contains("mask")),
        other => panic!("wrong-length mask: {other:?}"),
    }
    assert!(
        matches!(VecEnv::new(0, EnvConfig::default()), Err(Error::InvalidValue { field, .. }) if field == "num_envs")
    );

    let cases: [(&str, &str); 6] = [
        ("action = \"jetpack\"", "action"),
        ("autoreset = \"sometimes\"", "autoreset"),
        ("decimation = 0", "env.decimation"),
        ("[reset]\nposition = [-0.1, 0.0, 0.0]", "env.reset.position[0]"),
        ("[randomize]\nmass = 1.5", "env.randomize.mass"),
        ("[termination]\nmax_tilt = -1.0", "env.termination.max_tilt"),
    ];
    for (text, field) in cases {
        let e = EnvConfig::from_toml(text).expect_err(text);
        assert!(message(e).contains(field), "{text}: the error does not name {field}");
    }
    let e = EnvConfig::from_toml("[reward]\nalive = 1.0\nbonus = 3.0").expect_err("unknown key");
    assert!(message(e).contains("bonus"));
    let mut bad = EnvConfig::default();
    bad.limits.rates = [6.0, f32::NAN, 3.0];
    assert!(matches!(VecEnv::new(2, bad), Err(Error::InvalidValue { field, .. }) if field == "env.limits.rates[1]"));
}

/// NaN and infinite actions terminate their own drones (held where they were); every
/// other drone gets exactly what it gets without them.
#[test]
fn non_finite_actions_terminate_only_their_drone() {
    let n = 6;
    let mut with_nan = VecEnv::new(n, EnvConfig::default()).expect("env");
    let mut clean = VecEnv::new(n, EnvConfig::default()).expect("env");
    let d = clean.obs_dim();
    let good = vec![0.1f32; 4 * n];
    let mut bad = good.clone();
    bad[4 + 2] = f32::NAN;
    bad[4 * 4] = f32::INFINITY;
    let before = with_nan.reset(None, Some(&[false; 6])).expect("obs");
    let (a, b) = (with_nan.step(&bad).expect("NaN actions are not an error"), clean.step(&good).expect("step"));
    for i in 0..n {
        if i == 1 || i == 4 {
            assert!(a.terminated[i] && a.reason[i] == EndReason::InvalidAction as u8, "drone {i}");
            let held = &a.obs[i * d..(i + 1) * d];
            assert_eq!(held[..18], before[i * d..i * d + 18], "drone {i} moved on a NaN action");
            assert!(a.obs[i * d..(i + 1) * d].iter().all(|x| x.is_finite()));
        } else {
            assert_eq!(a.obs[i * d..(i + 1) * d], b.obs[i * d..(i + 1) * d], "drone {i}");
            assert_eq!(a.reward[i], b.reward[i]);
            assert!(!a.terminated[i]);
        }
    }
    // The next step resets them (next-step autoreset); every observation stays finite.
    let r = with_nan.step(&good).expect("step");
    assert!(!r.terminated[1] && r.reward[1] == 0.0 && r.obs.iter().all(|x| x.is_finite()));
}
