//! Argument parsing and the subcommands.

mod bench;
mod bench_env;
mod lqr;
mod machine;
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
    use quadbatch::ControllerKind as C;
    [C::Cascaded, C::Lqr, C::Direct, C::Rate]
        .into_iter()
        .find(|c| c.name() == s)
        .ok_or_else(|| format!("unknown controller `{s}`; expected cascaded, lqr, direct or rate"))
}

/// Parses an integrator name.
fn parse_integrator(s: &str) -> Result<quadbatch::Integrator, String> {
    quadbatch::Integrator::from_name(s)
        .ok_or_else(|| format!("unknown integrator `{s}`; expected euler, semi-implicit-euler or rk4"))
}

/// An error and its causes as one line, each cause said once: a cause whose text the
/// message so far already holds is left out, and one that starts with the end of the
/// message so far (e.g. the path a context names) continues it instead of repeating it.
/// `writing /x` ← `/x: No such file or directory` ← `No such file or directory` reads
/// `writing /x: No such file or directory`.
pub fn error_text(e: &anyhow::Error) -> String {
    let mut text = String::new();
    for cause in e.chain() {
        text = join_cause(text, &cause.to_string());
    }
    text
}

/// Appends `cause` to `text` (see [`error_text`]).
fn join_cause(text: String, cause: &str) -> String {
    let cause = cause.trim();
    if text.is_empty() {
        return cause.to_string();
    }
    if cause.is_empty() || text.contains(cause) {
        return text;
    }
    // The longest tail of `text`, starting at a word, that `cause` starts with.
    let starts = std::iter::once(0).chain(text.match_indices(' ').map(|(i, _)| i + 1));
    for start in starts {
        let tail = &text[start..];
        if !tail.is_empty() && cause.starts_with(tail) {
            return format!("{}{cause}", &text[..start]);
        }
    }
    format!("{text}: {cause}")
}

#[cfg(test)]
mod tests {
    use super::join_cause;

    #[test]
    fn causes_are_said_once() {
        let t = ["writing /x", "/x: No such file or directory", "No such file or directory"]
            .into_iter()
            .fold(String::new(), join_cause);
        assert_eq!(t, "writing /x: No such file or directory");
        let t = ["writing out", "out/gain_sets.csv: Permission denied", "Permission denied"]
            .into_iter()
            .fold(String::new(), join_cause);
        assert_eq!(t, "writing out/gain_sets.csv: Permission denied");
        let t = ["running the sweep", "backend `gpu`: lost"].into_iter().fold(String::new(), join_cause);
        assert_eq!(t, "running the sweep: backend `gpu`: lost");
    }
}
