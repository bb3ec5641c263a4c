//! `quadbatch sweep` and `quadbatch merge`.

use anyhow::Context;
use clap::Args;
use quadbatch::sweep::checkpoint::{self, Checkpoint};
use quadbatch::sweep::{self, merge, output, Metric, RunOptions, Shard, SweepSpec, DEFAULT_MAX_BATCH};
use quadbatch::BackendKind;
use std::io::{IsTerminal, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Instant;

#[derive(Args, Debug)]
pub struct SweepArgs {
    /// Sweep spec (TOML). Without it, the built-in default runs (see --print-spec).
    spec: Option<PathBuf>,
    /// Output folder (created): gain_sets.csv, summary.json, heatmap_*.png, and
    /// checkpoint.json while the sweep runs. A folder that holds another sweep's results
    /// is refused unless --force.
    #[arg(long, default_value = "sweep-out")]
    out: PathBuf,
    /// Continue the interrupted sweep whose output folder is DIR (from its
    /// checkpoint.json): the spec, seed, shard, backend and batch size it ran with; the
    /// result is the same as an uninterrupted run's.
    #[arg(long, value_name = "DIR", conflicts_with_all = ["out", "shard", "seed", "print_spec"])]
    resume: Option<PathBuf>,
    /// Write into --out even if it holds another sweep's results (they are removed).
    #[arg(long)]
    force: bool,
    /// Backend: cpu, gpu or auto (default: the spec's, which defaults to cpu).
    #[arg(long, value_parser = super::parse_backend)]
    backend: Option<BackendKind>,
    /// Most drones built and flown at once (bounds memory: about 800 bytes per drone;
    /// shrunk to what fits in the memory available). Default 1048576, or on --resume the
    /// interrupted run's.
    #[arg(long)]
    max_batch: Option<usize>,
    /// Run only shard i of n (0-based) of the gain sets, e.g. 2/8; combine with `merge`.
    #[arg(long, default_value = "0/1", value_parser = parse_shard)]
    shard: Shard,
    /// Override the spec's seed.
    #[arg(long)]
    seed: Option<u64>,
    /// Rayon threads of the CPU backend (default: one per core).
    #[arg(long)]
    threads: Option<usize>,
    /// Print the built-in spec (a starting point for your own) and exit.
    #[arg(long)]
    print_spec: bool,
}

#[derive(Args, Debug)]
pub struct MergeArgs {
    /// The output folders of every shard of one sweep.
    #[arg(required = true)]
    dirs: Vec<PathBuf>,
    /// Output folder of the merged result (created).
    #[arg(long)]
    out: PathBuf,
}

fn parse_shard(s: &str) -> Result<Shard, String> {
    s.parse().map_err(|e: quadbatch::Error| e.to_string())
}

/// What a sweep runs: the spec (and its TOML text), where it writes, and how.
struct Job {
    spec: SweepSpec,
    spec_toml: String,
    name: String,
    out: PathBuf,
    backend: Option<BackendKind>,
    max_batch: usize,
    shard: Shard,
    resume: Option<sweep::SweepOutcome>,
}

fn fresh_job(args: &SweepArgs) -> anyhow::Result<Job> {
    let (spec_toml, name) = match &args.spec {
        Some(path) => (quadbatch::config_file::read_text(path)?, path.display().to_string()),
        None => (sweep::BUILTIN_SPEC.to_string(), "<built-in>".to_string()),
    };
    let mut spec = SweepSpec::from_toml(&spec_toml, Path::new(&name))?;
    if let Some(seed) = args.seed {
        spec.seed = seed;
    }
    spec.validate(Path::new(&name))?;
    if args.force {
        checkpoint::clear_out_dir(&args.out)?;
    } else {
        checkpoint::check_out_dir(&args.out, &spec, args.shard)?;
    }
    Ok(Job {
        spec,
        spec_toml,
        name,
        out: args.out.clone(),
        backend: args.backend,
        max_batch: args.max_batch.unwrap_or(DEFAULT_MAX_BATCH),
        shard: args.shard,
        resume: None,
    })
}

fn resume_job(args: &SweepArgs, dir: &Path) -> anyhow::Result<Job> {
    let c = Checkpoint::read(dir)?.ok_or_else(|| {
        anyhow::anyhow!(
            "{}: no {} to resume from (a finished sweep leaves none; an interrupted one keeps it)",
            dir.display(),
            checkpoint::CHECKPOINT_FILE
        )
    })?;
    let spec = c.spec()?;
    if let Some(path) = &args.spec {
        let given = SweepSpec::load(path)?;
        let mut theirs = spec.clone();
        theirs.seed = given.seed;
        if serde_json::to_value(&given)? != serde_json::to_value(&theirs)? {
            anyhow::bail!(
                "{}: its checkpoint is of spec {}, which differs from {}; run without the spec to resume it",
                dir.display(),
                c.spec_file,
                path.display()
            );
        }
    }
    let resume = c.outcome(dir, &spec)?;
    Ok(Job {
        spec,
        spec_toml: c.spec_toml.clone(),
        name: c.spec_file.clone(),
        out: dir.to_path_buf(),
        backend: args.backend.or(c.backend),
        max_batch: args.max_batch.unwrap_or(c.run.max_batch),
        shard: c.run.shard,
        resume: Some(resume),
    })
}

pub fn sweep(args: SweepArgs) -> anyhow::Result<()> {
    if args.print_spec {
        print!("{}", sweep::BUILTIN_SPEC);
        return Ok(());
    }
    let job = match &args.resume {
        Some(dir) => resume_job(&args, dir)?,
        None => fresh_job(&args)?,
    };
    if let Some(k) = args.threads {
        rayon::ThreadPoolBuilder::new().num_threads(k).build_global().context("setting up the thread pool")?;
    }

    let stop = Arc::new(AtomicBool::new(false));
    {
        let stop = stop.clone();
        let out = job.out.clone();
        let handler = ctrlc::set_handler(move || {
            if stop.swap(true, Ordering::SeqCst) {
                eprintln!(
                    "\ninterrupted again: exiting; the completed batches are in {}, `--resume {}` continues",
                    out.join(checkpoint::CHECKPOINT_FILE).display(),
                    out.display()
                );
                std::process::exit(130);
            }
            eprintln!("\nCtrl-C: stopping after the current batch (press again to abort)");
        });
        if let Err(e) = handler {
            eprintln!("warning: cannot install the Ctrl-C handler ({e}); Ctrl-C will abort (the checkpoint keeps the completed batches)");
        }
    }

    let opts = RunOptions { backend: job.backend, max_batch: job.max_batch, shard: job.shard, ..RunOptions::default() };
    let show = std::io::stderr().is_terminal();
    let steps = job.spec.steps();
    let mut last = Instant::now();
    std::fs::create_dir_all(&job.out)
        .map_err(|source| quadbatch::Error::Io { path: job.out.clone(), source })
        .with_context(|| format!("writing {}", job.out.display()))?;
    let outcome = sweep::run_resumable(
        &job.spec,
        &opts,
        &stop,
        job.resume,
        |p| {
            if !show || (last.elapsed().as_secs_f64() < 0.1 && p.drone_steps_done < p.drone_steps_total) {
                return;
            }
            last = Instant::now();
            eprint!("\r{}", progress_line(p, steps));
            let _ = std::io::stderr().flush();
        },
        |so_far| Checkpoint::new(&job.spec, &job.spec_toml, &job.name, job.backend, so_far)?.write(&job.out),
    )
    .context("running the sweep")?;
    if show {
        eprintln!();
    }
    let out = &job.out;
    for note in &outcome.info.notes {
        eprintln!("note: {note}");
    }
    let summary = output::write(out, &job.spec, &job.name, &outcome, Vec::new())
        .with_context(|| format!("writing {}", out.display()))?;
    if outcome.info.partial {
        // Keep the checkpoint current (a stop before the first batch wrote none).
        Checkpoint::new(&job.spec, &job.spec_toml, &job.name, job.backend, &outcome)?.write(out)?;
    } else {
        Checkpoint::remove(out)?;
    }
    print_report(&summary, &outcome.rows, out);
    if let Some(error) = &outcome.info.stopped_by {
        anyhow::bail!(
            "{error}; {} of {} gain sets flown, their results are in {} (marked partial); `--resume {}` continues",
            outcome.info.gain_sets_done,
            outcome.info.gain_set_range[1] - outcome.info.gain_set_range[0],
            out.display(),
            out.display()
        );
    }
    if outcome.info.partial {
        eprintln!(
            "stopped early: {} of {} gain sets flown; the results so far are in {} (marked partial); `--resume {}` continues",
            outcome.info.gain_sets_done,
            outcome.info.gain_set_range[1] - outcome.info.gain_set_range[0],
            out.display(),
            out.display()
        );
        std::process::exit(130);
    }
    Ok(())
}

pub fn merge(args: MergeArgs) -> anyhow::Result<()> {
    let summary = merge::merge(&args.dirs, &args.out).context("merging the shards")?;
    let rows = output::read_csv(&args.out.join(output::CSV_FILE), &summary.spec)?;
    print_report(&summary, &rows, &args.out);
    Ok(())
}

fn progress_line(p: &sweep::Progress, steps: u64) -> String {
    let frac = p.drone_steps_done as f64 / p.drone_steps_total.max(1) as f64;
    let rate = p.drone_steps_done as f64 / p.elapsed_s.max(1e-9);
    let eta = if frac > 0.0 { p.elapsed_s * (1.0 - frac) / frac } else { f64::NAN };
    let bar: String = (0..30).map(|k| if (k as f64) < frac * 30.0 { '#' } else { '.' }).collect();
    format!(
        "[{bar}] {:5.1} %  {} drones/s  ({} drone-steps/s)  ETA {:.1} s   ",
        100.0 * frac,
        super::table::sci(rate / steps.max(1) as f64),
        super::table::sci(rate),
        eta
    )
}

fn num(x: f64) -> String {
    if x.is_finite() {
        format!("{x:.4}")
    } else {
        "—".into()
    }
}

/// Prints the report to stdout; a closed pipe (`| head`) is not an error.
fn print_report(summary: &output::SummaryFile, rows: &[sweep::GainSetResult], out: &Path) {
    let _ = std::io::stdout().lock().write_all(report(summary, rows, out).as_bytes());
}

fn report(summary: &output::SummaryFile, rows: &[sweep::GainSetResult], out: &Path) -> String {
    use std::fmt::Write as _;
    let mut text = String::new();
    let run = &summary.run;
    let mut header: Vec<&str> = vec!["rank", "set"];
    header.extend(summary.swept_gains.iter().map(|s| s.as_str()));
    header.extend(["cost", "failed", "rms err m", "max err p90 m", "settle p90 s", "effort"]);
    let table: Vec<Vec<String>> = output::best(rows, summary.spec.output.top.max(1) as usize)
        .into_iter()
        .map(|(rank, r)| {
            let s = &r.stats;
            let mut v = vec![rank.to_string(), r.index.to_string()];
            v.extend(r.gains.iter().map(|g| format!("{g}")));
            v.push(num(r.cost));
            v.push(format!("{:.0} %", 100.0 * s.failure_rate()));
            v.push(num(s.metric(Metric::RmsError).mean));
            v.push(num(s.metric(Metric::MaxError).p90));
            v.push(num(s.metric(Metric::SettleTime).p90));
            v.push(num(s.metric(Metric::Effort).mean));
            v
        })
        .collect();
    let _ = writeln!(text, "{}\n", super::table::render(&header, &table));
    let _ = writeln!(
        text,
        "{} gain sets × {} drones × {} steps ({}), {} batches; shard {}",
        run.gain_sets_done,
        run.repetitions,
        run.steps,
        summary.spec.sweep.method.name(),
        run.batches,
        run.shard
    );
    let _ = writeln!(text, "backend    {}", run.backend_note);
    let _ = writeln!(
        text,
        "wall time  {:.2} s ({:.2} s stepping), {} drone-steps/s",
        run.wall_s,
        run.stepping_s,
        super::table::sci(run.drone_steps_per_s)
    );
    let _ = writeln!(text, "results    {}", out.display());
    text
}
