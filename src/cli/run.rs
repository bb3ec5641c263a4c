//! `quadbatch run`.

use anyhow::Context;
use clap::Args;
use quadbatch::scenario::{run_scenario, RunSummary, Scenario};
use quadbatch::{BackendKind, Integrator};
use std::io::Write;
use std::path::PathBuf;

#[derive(Args, Debug)]
pub struct RunArgs {
    /// Scenario file (TOML). Without it, the built-in default runs.
    scenario: Option<PathBuf>,
    /// Override the number of drones.
    #[arg(long)]
    drones: Option<usize>,
    /// Backend: cpu, gpu or auto.
    #[arg(long, value_parser = super::parse_backend)]
    backend: Option<BackendKind>,
    /// Override the integrator: euler, semi-implicit-euler or rk4.
    #[arg(long, value_parser = super::parse_integrator)]
    integrator: Option<Integrator>,
    /// Override the simulated duration (s).
    #[arg(long)]
    duration: Option<f32>,
    /// Print one JSON object instead of the table.
    #[arg(long)]
    json: bool,
}

pub fn run(args: RunArgs) -> anyhow::Result<()> {
    let (mut scenario, name) = match &args.scenario {
        Some(path) => (Scenario::load(path)?, path.clone()),
        None => (Scenario::default(), PathBuf::from("<built-in>")),
    };
    if let Some(n) = args.drones {
        scenario.drones = n;
    }
    if let Some(b) = args.backend {
        scenario.backend = b;
    }
    if let Some(i) = args.integrator {
        scenario.sim.integrator = i;
    }
    if let Some(d) = args.duration {
        scenario.sim.duration = Some(d);
    }
    scenario.validate(&name)?;
    let show_progress = !args.json && std::io::IsTerminal::is_terminal(&std::io::stderr());
    let summary = run_scenario(&scenario, name, 250, |done, total| {
        if show_progress {
            eprint!("\r{:>5.1} %", 100.0 * done as f64 / total as f64);
            let _ = std::io::stderr().flush();
        }
    })
    .context("running the scenario")?;
    if show_progress {
        eprint!("\r");
    }
    if args.json {
        println!("{}", serde_json::to_string(&summary)?);
    } else {
        print_summary(&summary);
    }
    Ok(())
}

fn print_summary(s: &RunSummary) {
    println!("scenario   {}", s.scenario.display());
    println!("backend    {}", s.backend);
    println!("drones     {} for {:.2} s ({} steps, {})", s.drones, s.sim_time_s, s.steps, s.integrator);
    println!("converged  {} / {}   diverged {}   crashed {}", s.converged, s.drones, s.diverged, s.crashed);
    let row = |name: &str, p: &quadbatch::scenario::Percentiles, unit: &str| {
        vec![
            format!("{name} ({unit})"),
            format!("{:.4}", p.p50),
            format!("{:.4}", p.p90),
            format!("{:.4}", p.p99),
            format!("{:.4}", p.max),
        ]
    };
    println!();
    println!(
        "{}",
        super::table::render(
            &["per drone", "p50", "p90", "p99", "max"],
            &[
                row("RMS position error", &s.rms_position_error_percentiles_m, "m"),
                row("final position error", &s.final_position_error_percentiles_m, "m"),
                row("settle time", &s.settle_time_percentiles_s, "s"),
            ]
        )
    );
    println!();
    println!("wall time  {:.3} s   ({} drone-steps/s)", s.wall_s, super::table::sci(s.drone_steps_per_s));
}
