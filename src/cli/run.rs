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
    // Before anything is allocated: a batch that does not fit is an error that says
    // how much it needs and how much there is, not an allocation abort.
    scenario.check_memory(&name)?;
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
        println!("{}", serde_json::to_string(&summary_json(&summary)?)?);
    } else {
        print_summary(&summary);
    }
    Ok(())
}

/// Drones that ran to the end (not diverged or crashed): the error statistics are over
/// these.
fn ran_to_end(s: &RunSummary) -> usize {
    s.drones.saturating_sub(s.diverged + s.crashed)
}

/// The summary as JSON, with `failed` and `ran_to_end` counts; when no drone ran to the
/// end the error statistics have no data and are `null` (not 0, which reads as perfect).
fn summary_json(s: &RunSummary) -> anyhow::Result<serde_json::Value> {
    let mut v = serde_json::to_value(s)?;
    let ran = ran_to_end(s);
    if let Some(obj) = v.as_object_mut() {
        obj.insert("failed".into(), (s.drones - ran).into());
        obj.insert("ran_to_end".into(), ran.into());
        if ran == 0 {
            for key in [
                "rms_position_error_m",
                "rms_position_error_percentiles_m",
                "final_position_error_percentiles_m",
                "settle_time_percentiles_s",
            ] {
                obj.insert(key.into(), serde_json::Value::Null);
            }
        }
    }
    Ok(v)
}

fn print_summary(s: &RunSummary) {
    println!("scenario   {}", s.scenario.display());
    println!("backend    {}", s.backend);
    println!("drones     {} for {:.2} s ({} steps, {})", s.drones, s.sim_time_s, s.steps, s.integrator);
    println!("converged  {} / {}   diverged {}   crashed {}", s.converged, s.drones, s.diverged, s.crashed);
    let ran = ran_to_end(s);
    if ran < s.drones {
        println!(
            "failed     {} of {} (diverged {}, crashed {}); statistics over the {ran} that ran to the end",
            s.drones - ran,
            s.drones,
            s.diverged,
            s.crashed
        );
    }
    // No drone ran to the end: no data, not zeros.
    let cell = |x: f64| if ran == 0 { "—".to_string() } else { format!("{x:.4}") };
    let row = |name: &str, p: &quadbatch::scenario::Percentiles, unit: &str| {
        vec![format!("{name} ({unit})"), cell(p.p50), cell(p.p90), cell(p.p99), cell(p.max)]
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
