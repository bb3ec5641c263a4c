//! `quadbatch bench`: headless throughput.

use clap::Args;
use quadbatch::trajectory::Trajectory;
use quadbatch::{
    BackendKind, ControllerKind, InitialState, Integrator, PerDrone, RandomDisturbance, Setpoint, Sim, SimConfig,
    Status,
};
use serde::Serialize;
use std::time::Instant;

#[derive(Args, Debug)]
pub struct BenchArgs {
    /// Backends, comma-separated: cpu, gpu, auto.
    #[arg(long, value_delimiter = ',', default_value = "cpu", value_parser = super::parse_backend)]
    backend: Vec<BackendKind>,
    /// Drone counts, comma-separated.
    #[arg(long, value_delimiter = ',', default_value = "1,1024,65536,1048576")]
    drones: Vec<usize>,
    /// Integrators, comma-separated.
    #[arg(long, value_delimiter = ',', default_value = "euler,rk4", value_parser = super::parse_integrator)]
    integrator: Vec<Integrator>,
    /// Physics steps per `step` call (the GPU runs them in one dispatch; the CPU keeps
    /// each chunk of drones in cache for all of them). 1 = lockstep, as a learning loop
    /// that reads every observation would run.
    #[arg(long, default_value_t = 100)]
    steps_per_call: u32,
    /// Keep stepping until at least this much wall time has passed (s).
    #[arg(long, default_value_t = 1.0)]
    min_time: f64,
    /// Controllers, comma-separated: cascaded, lqr (a hover LQR designed per parameter
    /// set, with flatness feed-forward), direct (rotor commands held: isolates the
    /// dynamics).
    #[arg(long, value_delimiter = ',', default_value = "cascaded", value_parser = super::parse_controller)]
    controller: Vec<ControllerKind>,
    /// The same as `--controller direct`.
    #[arg(long, conflicts_with = "controller")]
    no_controller: bool,
    /// Fly a shared figure-8 trajectory (sampled in the step, full flatness feed-forward)
    /// instead of a 1 m step.
    #[arg(long)]
    trajectory: bool,
    /// Turn on random gusts and impulses (drawn in the step for every drone).
    #[arg(long)]
    gusts: bool,
    /// Print one JSON object per configuration instead of the table.
    #[arg(long)]
    json: bool,
    /// Measure the vectorized environment on this task (hover, waypoint, track) instead
    /// of a plain batch: env steps/s and physics drone-steps/s, next to a plain batch
    /// with the same controller and `--decimation` steps per call.
    #[arg(long, value_parser = super::bench_env::parse_task)]
    env: Option<quadbatch::env::Task>,
    /// With `--env`: physics steps per env step.
    #[arg(long, default_value_t = 10)]
    decimation: u32,
    /// With `--env`: domain randomization at every reset, the same relative half-width
    /// for mass, inertia, thrust coefficient, torque ratio, rotor time constants and
    /// drag (0 = off).
    #[arg(long, default_value_t = 0.0)]
    randomize: f32,
    /// With `--env`: action mode (rotor-thrusts, ctbr, attitude, velocity, position).
    #[arg(long, default_value = "ctbr", value_parser = super::bench_env::parse_action)]
    action: String,
    /// With `--env`: the vehicle (quadrotor, planar).
    #[arg(long, default_value = "quadrotor", value_parser = super::bench_env::parse_vehicle)]
    vehicle: super::bench_env::EnvVehicleKind,
}

#[derive(Serialize)]
struct Record {
    backend: String,
    device: String,
    /// The processor's model string and the logical cores the process may use.
    cpu_model: String,
    cores: usize,
    drones: usize,
    /// Drones flagged diverged or crashed by the end (their steps still count: a failed
    /// drone is frozen but stepped).
    failed: usize,
    steps: u64,
    steps_per_call: u32,
    integrator: &'static str,
    controller: &'static str,
    rotor_lag: bool,
    metrics: bool,
    trajectory: bool,
    gusts: bool,
    threads: usize,
    wall_s: f64,
    drone_steps_per_s: f64,
    bytes_per_drone: f64,
}

pub fn bench(args: BenchArgs) -> anyhow::Result<()> {
    if let Some(task) = args.env {
        return bench_env(task, &args);
    }
    let controllers = if args.no_controller { vec![ControllerKind::Direct] } else { args.controller.clone() };
    let mut rows = Vec::new();
    for &backend in &args.backend {
        for &controller in &controllers {
            for &integrator in &args.integrator {
                for &n in &args.drones {
                    // A size that does not fit in the memory there is is skipped, with why.
                    let footprint = quadbatch::quadrotor::footprint(false, controller == ControllerKind::Lqr);
                    let request = format!("bench {} N = {n}", backend.name());
                    if let Err(e) = quadbatch::memory::check_host(&request, n as u64, &footprint) {
                        eprintln!("  skipping: {e}");
                        continue;
                    }
                    let r = measure(backend, integrator, controller, n, &args)?;
                    if args.json {
                        println!("{}", serde_json::to_string(&r)?);
                    } else {
                        eprintln!(
                            "  {} {} {} N={} ... {} drone-steps/s{}",
                            r.backend,
                            r.controller,
                            r.integrator,
                            r.drones,
                            super::table::sci(r.drone_steps_per_s),
                            if r.failed > 0 { format!(" ({} drones failed)", r.failed) } else { String::new() }
                        );
                    }
                    rows.push(r);
                }
            }
        }
    }
    if !args.json {
        let table: Vec<Vec<String>> = rows
            .iter()
            .map(|r| {
                vec![
                    r.backend.clone(),
                    r.integrator.to_string(),
                    r.controller.to_string(),
                    r.drones.to_string(),
                    r.failed.to_string(),
                    r.steps.to_string(),
                    format!("{:.3}", r.wall_s),
                    super::table::sci(r.drone_steps_per_s),
                    format!("{:.1}", 1e9 / r.drone_steps_per_s),
                ]
            })
            .collect();
        println!(
            "{}",
            super::table::render(
                &[
                    "backend",
                    "integrator",
                    "controller",
                    "drones",
                    "failed",
                    "steps",
                    "wall s",
                    "drone-steps/s",
                    "ns/drone-step"
                ],
                &table
            )
        );
        if let (Some(first), Some(largest)) = (rows.first(), rows.iter().max_by_key(|r| r.drones)) {
            println!(
                "device: {}; {} steps per call; rotor lag and metrics on; trajectory {}; gusts {}; {:.0} bytes/drone of host memory at N = {}",
                first.device,
                first.steps_per_call,
                if first.trajectory { "figure-8" } else { "off (1 m step)" },
                if first.gusts { "on" } else { "off" },
                largest.bytes_per_drone,
                largest.drones
            );
            println!("machine: {}, {} cores", first.cpu_model, first.cores);
        }
    }
    Ok(())
}

fn measure(
    backend: BackendKind,
    integrator: Integrator,
    controller: ControllerKind,
    n: usize,
    args: &BenchArgs,
) -> anyhow::Result<Record> {
    let disturbance = if args.gusts {
        RandomDisturbance {
            seed: 1,
            gust_std: [0.002, 0.002, 0.001],
            gust_tau: 0.5,
            impulse_rate: 1.0,
            impulse_force_std: 2e-4,
            impulse_torque_std: 1e-7,
        }
    } else {
        RandomDisturbance::default()
    };
    let config = SimConfig { integrator, controller, disturbance, ..SimConfig::default() };
    // Every drone flies a 1 m step (or a figure-8) so the controller and the rotors are busy.
    let mut builder = Sim::builder(n)
        .initial(InitialState::at([0.0, 0.0, 0.0]))
        .setpoints(PerDrone::shared(Setpoint::at([1.0, 0.0, 1.0], 0.5)))
        .config(config)
        .backend(backend);
    if args.trajectory {
        builder = builder.trajectories(Trajectory::figure8([0.0, 0.0, 1.0], 1.0, 0.5, 5.0, 4)?);
    }
    let mut sim = builder.build()?;
    let k = args.steps_per_call.max(1);
    sim.step(k)?; // warm-up: caches, thread pool, GPU pipelines
    let mut steps = 0u64;
    let start = Instant::now();
    loop {
        sim.step(k)?;
        steps += k as u64;
        if start.elapsed().as_secs_f64() >= args.min_time {
            break;
        }
    }
    let wall = start.elapsed().as_secs_f64();
    Ok(Record {
        backend: sim.backend().name().to_string(),
        device: sim.backend_note().to_string(),
        cpu_model: super::machine::cpu_model(),
        cores: super::machine::cores(),
        drones: n,
        failed: (0..n).filter(|&i| matches!(sim.status(i), Status::Diverged | Status::Crashed)).count(),
        steps,
        steps_per_call: k,
        integrator: integrator.name(),
        controller: controller.name(),
        rotor_lag: true,
        metrics: true,
        trajectory: args.trajectory,
        gusts: args.gusts,
        threads: rayon::current_num_threads(),
        wall_s: wall,
        drone_steps_per_s: n as f64 * steps as f64 / wall,
        bytes_per_drone: sim.batch().memory_bytes() as f64 / n as f64,
    })
}

/// `bench --env`: one row per backend, integrator and drone count.
fn bench_env(task: quadbatch::env::Task, args: &BenchArgs) -> anyhow::Result<()> {
    let mut table = Vec::new();
    let mut device = String::new();
    for &backend in &args.backend {
        for &integrator in &args.integrator {
            for &n in &args.drones {
                let case = super::bench_env::EnvCase {
                    backend,
                    integrator,
                    task,
                    action: &args.action,
                    decimation: args.decimation.max(1),
                    randomize: args.randomize,
                    drones: n,
                    min_time: args.min_time,
                };
                let r = super::bench_env::measure_env(args.vehicle, &case)?;
                if args.json {
                    println!("{}", serde_json::to_string(&r)?);
                    continue;
                }
                let v = serde_json::to_value(&r)?;
                let f = |k: &str| v[k].as_f64().unwrap_or(f64::NAN);
                eprintln!(
                    "  {} {} N={} ... {} env steps/s",
                    v["backend"],
                    v["integrator"],
                    n,
                    super::table::sci(f("env_steps_per_s"))
                );
                device = v["device"].as_str().unwrap_or("").to_string();
                table.push(vec![
                    v["backend"].as_str().unwrap_or("").to_string(),
                    v["integrator"].as_str().unwrap_or("").to_string(),
                    n.to_string(),
                    super::table::sci(f("env_steps_per_s")),
                    super::table::sci(f("physics_drone_steps_per_s")),
                    super::table::sci(f("batch_drone_steps_per_s")),
                    format!("{:.2}", f("physics_drone_steps_per_s") / f("batch_drone_steps_per_s")),
                    v["episodes_ended"].to_string(),
                ]);
            }
        }
    }
    if !args.json {
        let header = [
            "backend",
            "integrator",
            "drones",
            "env steps/s",
            "physics drone-steps/s",
            "plain batch",
            "ratio",
            "episodes ended",
        ];
        println!("{}", super::table::render(&header, &table));
        println!(
            "{}, task {}, action {}, decimation {} (physics steps per env step), randomization ±{}; plain batch: the same controller, {} steps per call; device: {device}; machine: {}, {} cores",
            args.vehicle.name(),
            task.name(),
            args.action,
            args.decimation,
            args.randomize,
            args.decimation,
            super::machine::cpu_model(),
            super::machine::cores()
        );
    }
    Ok(())
}
