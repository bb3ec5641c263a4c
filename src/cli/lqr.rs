//! `quadbatch lqr`: an LQR design at hover, printed.

use anyhow::{bail, Context};
use clap::{Args, ValueEnum};
use quadbatch::control::lqr::{lqr, planar_linearization, quadrotor_linearization, LqrGain};
use quadbatch::linalg::Matrix;
use quadbatch::Preset;
use serde::Serialize;

#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
enum Vehicle {
    Quadrotor,
    Planar,
}

#[derive(Args, Debug)]
pub struct LqrArgs {
    /// Vehicle model: quadrotor (12 states, 4 inputs) or planar (6 states, 2 inputs).
    #[arg(long, value_enum, default_value = "quadrotor")]
    vehicle: Vehicle,
    /// Quadrotor preset whose parameters are the starting point: crazyflie, hummingbird.
    #[arg(long, default_value = "crazyflie", value_parser = parse_preset)]
    preset: Preset,
    /// Mass (kg). Required for the planar vehicle.
    #[arg(long)]
    mass: Option<f64>,
    /// Inertia: `Jx,Jy,Jz` (kg·m²) for the quadrotor, `J` for the planar vehicle.
    #[arg(long, value_delimiter = ',')]
    inertia: Option<Vec<f64>>,
    /// Diagonal of Q (12 values for the quadrotor, 6 for planar); default: Bryson's rule.
    #[arg(long, value_delimiter = ',')]
    q_diag: Option<Vec<f64>>,
    /// Diagonal of R (4 values for the quadrotor, 2 for planar); default: Bryson's rule.
    #[arg(long, value_delimiter = ',')]
    r_diag: Option<Vec<f64>>,
    /// Print one JSON object.
    #[arg(long)]
    json: bool,
}

fn parse_preset(s: &str) -> Result<Preset, String> {
    Preset::ALL
        .into_iter()
        .find(|p| p.name() == s)
        .ok_or_else(|| format!("unknown preset `{s}`; expected crazyflie or hummingbird"))
}

#[derive(Serialize)]
struct Output {
    vehicle: &'static str,
    states: Vec<&'static str>,
    inputs: Vec<&'static str>,
    #[serde(rename = "K")]
    k: Vec<Vec<f64>>,
    eigenvalues: Vec<[f64; 2]>,
    relative_residual: f64,
}

pub fn run(args: LqrArgs) -> anyhow::Result<()> {
    let (a, b, states, inputs, default_q, default_r, name) = match args.vehicle {
        Vehicle::Quadrotor => {
            let mut p = args.preset.params();
            if let Some(m) = args.mass {
                p.mass = m as f32;
            }
            if let Some(j) = &args.inertia {
                if j.len() != 3 {
                    bail!("--inertia takes 3 values (Jx,Jy,Jz) for the quadrotor, got {}", j.len());
                }
                p.inertia = [j[0] as f32, j[1] as f32, j[2] as f32];
            }
            p.validate("vehicle")?;
            let (a, b) = quadrotor_linearization(&p);
            let (q, r) = LqrGain::default_weights(&p);
            let states = vec![
                "px", "py", "pz", "vx", "vy", "vz", "theta_x", "theta_y", "theta_z", "omega_x", "omega_y", "omega_z",
            ];
            (a, b, states, vec!["T - m g", "tau_x", "tau_y", "tau_z"], q.to_vec(), r.to_vec(), "quadrotor")
        }
        Vehicle::Planar => {
            let m = args.mass.context("--mass is required for --vehicle planar")?;
            let j = match args.inertia.as_deref() {
                Some([j]) => *j,
                Some(v) => bail!("--inertia takes 1 value for the planar vehicle, got {}", v.len()),
                None => bail!("--inertia is required for --vehicle planar"),
            };
            for (field, x) in [("--mass", m), ("--inertia", j)] {
                if !(x.is_finite() && x > 0.0) {
                    bail!("{field} must be a finite number > 0, got {x}");
                }
            }
            let (a, b) = planar_linearization(m, j);
            let hover = m * quadbatch::model::GRAVITY;
            // Bryson's rule as for the quadrotor (0.2 m, 1 m/s, 0.3 rad, 3 rad/s; half the
            // hover thrust; a torque of 10 % of the hover thrust at a 0.1 m arm).
            let sq = |x: f64| 1.0 / (x * x);
            let q = vec![sq(0.2), sq(0.2), sq(1.0), sq(1.0), sq(0.3), sq(3.0)];
            let r = vec![sq(0.5 * hover), sq(0.1 * hover * 0.1)];
            (a, b, vec!["px", "py", "vx", "vy", "theta", "omega"], vec!["T - m g", "tau"], q, r, "planar")
        }
    };
    let q = args.q_diag.unwrap_or(default_q);
    let r = args.r_diag.unwrap_or(default_r);
    if q.len() != states.len() {
        bail!("--q-diag takes {} values for the {name} model, got {}", states.len(), q.len());
    }
    if r.len() != inputs.len() {
        bail!("--r-diag takes {} values for the {name} model, got {}", inputs.len(), r.len());
    }
    let sol = lqr(&a, &b, &Matrix::diag(&q), &Matrix::diag(&r))?;
    let out = Output {
        vehicle: name,
        states,
        inputs,
        k: sol.k.to_rows(),
        eigenvalues: sol.eigenvalues.iter().map(|&(re, im)| [re, im]).collect(),
        relative_residual: sol.relative_residual,
    };
    if args.json {
        println!("{}", serde_json::to_string(&out)?);
        return Ok(());
    }
    println!("LQR at hover, {name} model; u = -K x");
    let mut header = vec!["input \\ state"];
    header.extend(out.states.iter().copied());
    let rows: Vec<Vec<String>> = out
        .k
        .iter()
        .zip(&out.inputs)
        .map(|(row, input)| std::iter::once(input.to_string()).chain(row.iter().map(|x| format!("{x:.4}"))).collect())
        .collect();
    println!("{}", super::table::render(&header, &rows));
    println!("\nclosed-loop eigenvalues (all real parts < 0):");
    for [re, im] in &out.eigenvalues {
        println!("  {re:>12.5} {im:+.5}i");
    }
    println!("relative Riccati residual {:.2e}", out.relative_residual);
    Ok(())
}
