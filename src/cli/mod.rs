//! Argument parsing and the subcommands.

mod bench;
mod lqr;
mod run;
mod sweep;
mod table;

use clap::{Parser, Subcommand};

/// Batched quadrotor simulation on the CPU and GPU.
#[derive(Parser, Debug)]
#[command(name = "quadbatch", version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Fly N drones from a TOML scenario (or the built-in default) and summarize.
    Run(run::RunArgs),
    /// Headless throughput: backends × integrators × drone counts.
    Bench(bench::BenchArgs),
    /// Design an LQR controller at hover: print K and the closed-loop eigenvalues.
    Lqr(lqr::LqrArgs),
    /// Monte-Carlo gain sweep from a TOML spec (or the built-in default): CSV, JSON, PNG.
    Sweep(sweep::SweepArgs),
    /// Combine the output folders of the shards of one sweep into one result.
    Merge(sweep::MergeArgs),
}

pub fn main() -> anyhow::Result<()> {
    let cli = Cli::parse();
    match cli.command {
        Command::Run(args) => run::run(args),
        Command::Bench(args) => bench::bench(args),
        Command::Lqr(args) => lqr::run(args),
        Command::Sweep(args) => sweep::sweep(args),
        Command::Merge(args) => sweep::merge(args),
    }
}

/// Parses a backend name.
fn parse_backend(s: &str) -> Result<quadbatch::BackendKind, String> {
    quadbatch::BackendKind::from_name(s).ok_or_else(|| format!("unknown backend `{s}`; expected cpu, gpu or auto"))
}

/// Parses a controller name.
fn parse_controller(s: &str) -> Result<quadbatch::ControllerKind, String> {
    [quadbatch::ControllerKind::Cascaded, quadbatch::ControllerKind::Lqr, quadbatch::ControllerKind::Direct]
        .into_iter()
        .find(|c| c.name() == s)
        .ok_or_else(|| format!("unknown controller `{s}`; expected cascaded, lqr or direct"))
}

/// Parses an integrator name.
fn parse_integrator(s: &str) -> Result<quadbatch::Integrator, String> {
    quadbatch::Integrator::from_name(s)
        .ok_or_else(|| format!("unknown integrator `{s}`; expected euler, semi-implicit-euler or rk4"))
}
