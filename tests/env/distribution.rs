//! Explicit randomization distributions: sample means, standard deviations and extremes
//! of the drawn parameters against the distribution (within a few standard errors),
//! clipping, log-uniform draws, both vehicles; the TOML and JSON round trips; and each
//! validation error naming its field.

use quadbatch::env::{EnvConfig, PlanarEnvConfig, PlanarVecEnv, ScaleDistribution, VecEnv};

const N: usize = 4000;

fn stats(values: &[f64]) -> (f64, f64, f64, f64) {
    let n = values.len() as f64;
    let mean = values.iter().sum::<f64>() / n;
    let var = values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1.0);
    let min = values.iter().cloned().fold(f64::INFINITY, f64::min);
    let max = values.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
    (mean, var.sqrt(), min, max)
}

/// Standard normal CDF by Simpson's rule on the density from −10 to `x`.
fn phi(x: f64) -> f64 {
    let (a, steps) = (-10.0, 20_000);
    let h = (x - a) / steps as f64;
    let f = |t: f64| (-0.5 * t * t).exp() / (2.0 * std::f64::consts::PI).sqrt();
    let inner: f64 = (1..steps).map(|k| f(a + k as f64 * h) * if k % 2 == 1 { 4.0 } else { 2.0 }).sum();
    h / 3.0 * (f(a) + inner + f(x))
}

/// Uniform, normal (clip far out) and log-uniform factors of the quadrotor's mass,
/// thrust coefficient and drag: mean and standard deviation within 5 standard errors of
/// the distribution's, extremes inside the support and near its ends.
#[test]
fn drawn_factors_follow_their_distributions() {
    let mut config = EnvConfig::default();
    config.randomize.mass = ScaleDistribution::Uniform([0.8, 1.2]);
    config.randomize.thrust_coeff = ScaleDistribution::Normal { mean: 1.02, std: 0.05, clip: Some([0.8, 1.24]) };
    config.randomize.drag = ScaleDistribution::LogUniform([0.5, 2.0]);
    let env = VecEnv::new(N, config.clone()).expect("env");
    let p = config.nominal_params();
    let models = env.sim().batch().models();
    let n = N as f64;

    let mass: Vec<f64> = models.iter().map(|m| m.mass as f64 / p.mass as f64).collect();
    let (mean, std, min, max) = stats(&mass);
    let sigma = 0.4 / 12f64.sqrt();
    assert!((mean - 1.0).abs() < 5.0 * sigma / n.sqrt(), "uniform mean {mean}");
    assert!((std - sigma).abs() < 5.0 * sigma / (2.0 * n).sqrt() * 1.2, "uniform std {std} vs {sigma}");
    assert!(min >= 0.8 - 1e-6 && max <= 1.2 + 1e-6 && min < 0.802 && max > 1.198, "uniform [{min}, {max}]");

    let kf: Vec<f64> = models.iter().map(|m| m.k_f as f64 / p.thrust_coeff as f64).collect();
    let (mean, std, min, max) = stats(&kf);
    assert!((mean - 1.02).abs() < 5.0 * 0.05 / n.sqrt(), "normal mean {mean}");
    assert!((std - 0.05).abs() < 5.0 * 0.05 / (2.0 * n).sqrt(), "normal std {std}");
    // ±3σ is reached in 4000 draws (P(|z| > 3) = 0.27 %), the clip at ±4.4σ rarely.
    assert!(min >= 0.8 - 1e-6 && max <= 1.24 + 1e-6, "normal [{min}, {max}] outside the clip");
    assert!(min < 1.02 - 2.5 * 0.05 && max > 1.02 + 2.5 * 0.05, "normal [{min}, {max}]: no tails");
    // The rotor limits scale with k_f.
    for m in models.iter().take(50) {
        let f = m.k_f as f64 / p.thrust_coeff as f64;
        assert!((m.thrust_max as f64 / p.thrust_max as f64 - f).abs() < 1e-5, "thrust_max does not follow k_f");
    }

    // Log-uniform: ln f uniform in [ln 0.5, ln 2], per axis.
    for k in 0..3 {
        let ln: Vec<f64> = models.iter().map(|m| (m.drag[k] as f64 / p.drag[k] as f64).ln()).collect();
        let (mean, std, min, max) = stats(&ln);
        let (lo, hi) = (0.5f64.ln(), 2f64.ln());
        let sigma = (hi - lo) / 12f64.sqrt();
        assert!((mean - 0.0).abs() < 5.0 * sigma / n.sqrt(), "log-uniform mean of ln: {mean}");
        assert!((std - sigma).abs() < 6.0 * sigma / (2.0 * n).sqrt(), "log-uniform std of ln: {std} vs {sigma}");
        assert!(min >= lo - 1e-5 && max <= hi + 1e-5, "log-uniform [{min}, {max}]");
        assert!(min < lo + 0.01 && max > hi - 0.01, "log-uniform does not cover its range: [{min}, {max}]");
    }
}

/// A clip at −0.4σ: the share of draws sitting exactly on the low bound is `Φ(−0.4)`
/// (within 5 standard errors), none below it; the planar drone's inertia draws the same
/// way.
#[test]
fn a_clipped_normal_piles_up_at_its_bound_on_both_vehicles() {
    let dist = ScaleDistribution::Normal { mean: 1.0, std: 0.05, clip: Some([0.98, 1.1]) };
    let want = phi(-0.4);
    let se = (want * (1.0 - want) / N as f64).sqrt();

    let mut config = EnvConfig::default();
    config.randomize.mass = dist;
    let env = VecEnv::new(N, config.clone()).expect("env");
    let m0 = config.nominal_params().mass;
    let masses: Vec<f32> = env.sim().batch().models().iter().map(|m| m.mass).collect();

    let mut planar = PlanarEnvConfig::default();
    planar.randomize.inertia = dist;
    let penv = PlanarVecEnv::new(N, planar.clone()).expect("planar env");
    let j0 = planar.nominal_params().inertia;
    let inertias: Vec<f32> = penv.sim().models().iter().map(|m| m.inertia).collect();

    for (name, values, nominal) in [("mass", masses, m0), ("planar inertia", inertias, j0)] {
        let (low, high) = (nominal * 0.98, nominal * 1.1);
        assert!(values.iter().all(|&v| v >= low && v <= high), "{name}: a draw outside the clip");
        let at_low = values.iter().filter(|&&v| v == low).count() as f64 / N as f64;
        assert!((at_low - want).abs() < 5.0 * se, "{name}: {at_low} of the draws at the clip, Φ(−0.4) = {want}");
        let above = values.iter().filter(|&&v| v > nominal * 1.05).count() as f64 / N as f64;
        let want_above = 1.0 - phi(1.0);
        assert!((above - want_above).abs() < 5.0 * (want_above / N as f64).sqrt(), "{name}: upper tail {above}");
    }
    // A bare number keeps its meaning: the same draws as the uniform ± fraction.
    let mut a = EnvConfig::default();
    a.randomize.mass = 0.15.into();
    let mut b = EnvConfig::default();
    b.randomize.mass = ScaleDistribution::Uniform([0.85, 1.15]);
    let (ea, eb) = (VecEnv::new(64, a).expect("env"), VecEnv::new(64, b).expect("env"));
    for (x, y) in ea.sim().batch().models().iter().zip(eb.sim().batch().models()) {
        assert!((x.mass - y.mass).abs() <= 5e-7 * x.mass, "{} vs {}", x.mass, y.mass);
    }
}

#[test]
fn distributions_round_trip_through_toml_and_json() {
    let text = r#"
[randomize]
mass = 0.1
inertia = { uniform = [0.95, 1.05] }
thrust_coeff = { normal = { mean = 1.0, std = 0.05 }, clip = [0.8, 1.2] }
drag = { log-uniform = [0.5, 2.0] }
rotor_tau = { normal = { mean = 1.0, std = 0.1 } }
"#;
    let config = EnvConfig::from_toml(text).expect("parse");
    let r = config.randomize;
    assert_eq!(r.mass, ScaleDistribution::Fraction(0.1));
    assert_eq!(r.inertia, ScaleDistribution::Uniform([0.95, 1.05]));
    assert_eq!(r.thrust_coeff, ScaleDistribution::Normal { mean: 1.0, std: 0.05, clip: Some([0.8, 1.2]) });
    assert_eq!(r.drag, ScaleDistribution::LogUniform([0.5, 2.0]));
    assert_eq!(r.rotor_tau, ScaleDistribution::Normal { mean: 1.0, std: 0.1, clip: None });
    assert_eq!(r.torque_ratio, ScaleDistribution::Fraction(0.0));
    let written = toml::to_string(&config).expect("to toml");
    assert_eq!(EnvConfig::from_toml(&written).expect("reparse"), config, "{written}");
    let json = serde_json::to_value(&config).expect("to json");
    assert_eq!(json["randomize"]["mass"].as_f64().map(|x| x as f32), Some(0.1), "a bare number stays a number");
    assert_eq!(json["randomize"]["drag"]["log-uniform"][1].as_f64(), Some(2.0));
    assert_eq!(serde_json::from_value::<EnvConfig>(json).expect("from json"), config);

    let planar = PlanarEnvConfig::from_toml(text.replace("inertia = { uniform = [0.95, 1.05] }", "").as_str())
        .expect("planar parse");
    let written = toml::to_string(&planar).expect("to toml");
    assert_eq!(PlanarEnvConfig::from_toml(&written).expect("reparse"), planar, "{written}");
}

#[test]
fn each_distribution_error_names_its_field() {
    let cases: [(&str, &str); 13] = [
        ("mass = 1.0", "env.randomize.mass"),
        ("mass = { uniform = [1.2, 0.8] }", "env.randomize.mass.uniform[1]"),
        ("mass = { uniform = [0.0, 1.2] }", "env.randomize.mass.uniform[0]"),
        ("drag = { log-uniform = [-0.5, 2.0] }", "env.randomize.drag.log-uniform[0]"),
        ("thrust_coeff = { normal = { mean = 1.0, std = -0.1 } }", "env.randomize.thrust_coeff.normal.std"),
        (
            "thrust_coeff = { normal = { mean = 1.0, std = 0.05 }, clip = [1.1, 1.2] }",
            "env.randomize.thrust_coeff.clip",
        ),
        ("rotor_tau = { normal = { mean = 1.0, std = 0.05 }, clip = [0.0, 1.2] }", "env.randomize.rotor_tau.clip[0]"),
        ("mass = { normal = { mean = 1.0, std = 0.5 } }", "env.randomize.mass.normal"),
        ("inertia = { uniform = [0.7, 1.3] }", "env.randomize.inertia"),
        ("mass = { uniform = [0.8, 1.2], log-uniform = [0.8, 1.2] }", "mass"),
        ("mass = { uniform = [0.8, 1.2], clip = [0.9, 1.1] }", "clip"),
        ("mass = { gamma = [1.0, 2.0] }", "gamma"),
        ("drag = { normal = { mean = 1.0 } }", "std"),
    ];
    for (line, field) in cases {
        let text = format!("[randomize]\n{line}\n");
        let e = EnvConfig::from_toml(&text).expect_err(line);
        assert!(e.to_string().contains(field), "{line}: the error does not name {field}: {e}");
    }
    // The planar drone: every draw positive too, and no torque ratio.
    for (line, field) in [
        ("mass = { log-uniform = [0.0, 2.0] }", "env.randomize.mass.log-uniform[0]"),
        ("torque_ratio = { uniform = [0.9, 1.1] }", "env.randomize.torque_ratio"),
    ] {
        let e = PlanarEnvConfig::from_toml(&format!("[randomize]\n{line}\n")).expect_err(line);
        assert!(e.to_string().contains(field), "{line}: the error does not name {field}: {e}");
    }
    // Inertia factors that keep the triangle inequality at their extremes are accepted.
    EnvConfig::from_toml("[randomize]\ninertia = { uniform = [0.95, 1.05] }").expect("a valid inertia range");
}
