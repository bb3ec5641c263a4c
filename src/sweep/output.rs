//! The output folder: `gain_sets.csv` (one row per gain set, every statistic at full
//! precision, so shards merge exactly), `summary.json` (spec echo, run information, best
//! gain sets) and `heatmap_<x>_<y>.png`.

use super::gains::GainName;
use super::run::{GainSetResult, RunInfo, SweepOutcome};
use super::spec::SweepSpec;
use super::stats::{ranks, GainSetStats, Metric, Summary, METRICS};
use crate::error::{Error, Result};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// File name of the per-gain-set table.
pub const CSV_FILE: &str = "gain_sets.csv";
/// File name of the run summary.
pub const SUMMARY_FILE: &str = "summary.json";

/// One of the best gain sets, as listed in `summary.json`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct BestEntry {
    /// 1 = best.
    pub rank: u32,
    /// Gain-set index.
    pub index: u64,
    /// The swept gains.
    pub gains: BTreeMap<String, f32>,
    /// Cost (`null` in JSON if every drone failed).
    pub cost: Option<f64>,
    /// Fraction of drones that crashed or diverged.
    pub failure_rate: f64,
    /// Drones flown, crashed, diverged.
    pub drones: [u32; 3],
    /// Per metric, over the drones that did not fail (`null` if all failed).
    pub metrics: BTreeMap<String, Stat>,
}

/// A metric's [`Summary`] in `summary.json`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Stat {
    /// Mean.
    pub mean: Option<f64>,
    /// Median.
    pub p50: Option<f64>,
    /// 90th percentile.
    pub p90: Option<f64>,
    /// Maximum.
    pub max: Option<f64>,
}

/// One shard that went into a merged result.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ShardEntry {
    /// The shard's output folder, as given to `merge`.
    pub dir: String,
    /// Its run information.
    pub run: RunInfo,
}

/// `summary.json`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SummaryFile {
    /// Version of quadbatch that wrote it.
    pub quadbatch_version: String,
    /// The spec file as given, or `<built-in>`.
    pub spec_file: String,
    /// The spec's seed.
    pub seed: u64,
    /// The swept gains (CSV columns after `index`), in order.
    pub swept_gains: Vec<String>,
    /// How the run went (for a merge: totals over the shards, `wall_s` summed).
    pub run: RunInfo,
    /// The shards a merge combined (empty for a plain run).
    #[serde(default)]
    pub merged_from: Vec<ShardEntry>,
    /// The best gain sets, best first (`output.top` of them).
    pub best: Vec<BestEntry>,
    /// The files written beside it.
    pub files: Vec<String>,
    /// The spec, every default filled in.
    pub spec: SweepSpec,
}

/// The CSV header for these swept gains.
pub fn csv_header(names: &[GainName]) -> Vec<String> {
    let mut h = vec!["index".to_string()];
    h.extend(names.iter().map(|n| n.to_string()));
    h.extend(["drones", "crashed", "diverged", "failure_rate"].map(String::from));
    for m in Metric::ALL {
        h.extend(Summary::FIELDS.iter().map(|f| format!("{}_{f}", m.name())));
    }
    h.extend(["cost", "rank"].map(String::from));
    h
}

/// The CSV text: rows by index, ranks over these rows. Floats are written as the
/// shortest text that reads back to the same bits.
pub fn csv_text(names: &[GainName], rows: &[GainSetResult]) -> String {
    let rank = ranks(&rows.iter().map(|r| r.cost).collect::<Vec<_>>());
    let mut out = csv_header(names).join(",");
    out.push('\n');
    for (row, rank) in rows.iter().zip(rank) {
        let s = &row.stats;
        let _ = write!(out, "{}", row.index);
        for g in &row.gains {
            let _ = write!(out, ",{g}");
        }
        let _ = write!(out, ",{},{},{},{}", s.drones, s.crashed, s.diverged, s.failure_rate());
        for m in &s.metrics {
            for v in m.to_array() {
                let _ = write!(out, ",{v}");
            }
        }
        let _ = writeln!(out, ",{},{rank}", row.cost);
    }
    out
}

/// Reads a CSV written by [`csv_text`] back into rows (the costs recomputed from the
/// statistics under `spec`).
pub fn read_csv(path: &Path, spec: &SweepSpec) -> Result<Vec<GainSetResult>> {
    parse_csv(&crate::config_file::read_text(path)?, path, spec)
}

/// Parses the text of a CSV written by [`csv_text`] (`path` is only used in errors).
pub fn parse_csv(text: &str, path: &Path, spec: &SweepSpec) -> Result<Vec<GainSetResult>> {
    let bad = |line: usize, message: String| Error::Config {
        path: path.to_path_buf(),
        message: format!("line {line}: {message}"),
    };
    let names: Vec<GainName> = spec.dimensions()?.iter().map(|d| d.name).collect();
    let header = csv_header(&names);
    let mut lines = text.lines();
    let first = lines.next().unwrap_or_default();
    if first.split(',').collect::<Vec<_>>() != header {
        return Err(bad(
            1,
            format!("header `{first}` does not match the spec's swept gains (expected `{}`)", header.join(",")),
        ));
    }
    let d = names.len();
    let mut rows = Vec::new();
    for (k, line) in lines.enumerate() {
        let ln = k + 2;
        let cells: Vec<&str> = line.split(',').collect();
        if cells.len() != header.len() {
            return Err(bad(ln, format!("{} fields, expected {}", cells.len(), header.len())));
        }
        let f64_at = |c: usize| {
            cells[c].parse::<f64>().map_err(|_| bad(ln, format!("`{}`: not a number ({})", cells[c], header[c])))
        };
        let u_at = |c: usize| {
            cells[c].parse::<u64>().map_err(|_| bad(ln, format!("`{}`: not an integer ({})", cells[c], header[c])))
        };
        let gains = (0..d)
            .map(|k| {
                cells[1 + k]
                    .parse::<f32>()
                    .map_err(|_| bad(ln, format!("`{}`: not a number ({})", cells[1 + k], header[1 + k])))
            })
            .collect::<Result<Vec<f32>>>()?;
        let base = 1 + d;
        let mut metrics = [Summary::from_array([0.0; 4]); METRICS];
        for (m, slot) in metrics.iter_mut().enumerate() {
            let c = base + 4 + 4 * m;
            *slot = Summary::from_array([f64_at(c)?, f64_at(c + 1)?, f64_at(c + 2)?, f64_at(c + 3)?]);
        }
        let stats = GainSetStats {
            drones: u_at(base)? as u32,
            crashed: u_at(base + 1)? as u32,
            diverged: u_at(base + 2)? as u32,
            metrics,
        };
        let cost = stats.cost(&spec.cost);
        rows.push(GainSetResult { index: u_at(0)?, gains, stats, cost });
    }
    Ok(rows)
}

/// The best `k` rows, best first.
pub fn best(rows: &[GainSetResult], k: usize) -> Vec<(u32, &GainSetResult)> {
    let rank = ranks(&rows.iter().map(|r| r.cost).collect::<Vec<_>>());
    let mut v: Vec<(u32, &GainSetResult)> = rank.into_iter().zip(rows).collect();
    v.sort_by_key(|(r, _)| *r);
    v.truncate(k);
    v
}

fn finite(x: f64) -> Option<f64> {
    x.is_finite().then_some(x)
}

fn best_entries(names: &[GainName], rows: &[GainSetResult], k: usize) -> Vec<BestEntry> {
    best(rows, k)
        .into_iter()
        .map(|(rank, r)| BestEntry {
            rank,
            index: r.index,
            gains: names.iter().map(|n| n.to_string()).zip(r.gains.iter().copied()).collect(),
            cost: finite(r.cost),
            failure_rate: r.stats.failure_rate(),
            drones: [r.stats.drones, r.stats.crashed, r.stats.diverged],
            metrics: Metric::ALL
                .iter()
                .zip(&r.stats.metrics)
                .map(|(m, s)| {
                    let stat =
                        Stat { mean: finite(s.mean), p50: finite(s.p50), p90: finite(s.p90), max: finite(s.max) };
                    (m.name().to_string(), stat)
                })
                .collect(),
        })
        .collect()
}

/// Writes `bytes` to `path` through a temporary file in the same folder, synced and then
/// renamed over `path`: a reader (or a process killed at any moment) sees the old file or
/// the new one, never a truncated one.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    use std::io::Write as _;
    let io = |p: &Path| {
        let p = p.to_path_buf();
        move |source| Error::Io { path: p, source }
    };
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    let tmp = path.with_file_name(format!(".{name}.tmp-{}", std::process::id()));
    let result = (|| {
        let mut f = std::fs::File::create(&tmp).map_err(io(&tmp))?;
        f.write_all(bytes).map_err(io(&tmp))?;
        f.sync_all().map_err(io(&tmp))?;
        std::fs::rename(&tmp, path).map_err(io(path))
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result
}

/// Writes `gain_sets.csv`, the heat maps and `summary.json` into `dir` (created if
/// needed) and returns the summary. Each file is written atomically
/// ([`write_atomic`]); `summary.json`, which names the others, is removed first and
/// written last, so a folder with a `summary.json` always holds a complete, consistent
/// set.
pub fn write(
    dir: &Path,
    spec: &SweepSpec,
    spec_file: &str,
    outcome: &SweepOutcome,
    merged_from: Vec<ShardEntry>,
) -> Result<SummaryFile> {
    let io = |path: PathBuf| move |source| Error::Io { path, source };
    std::fs::create_dir_all(dir).map_err(io(dir.to_path_buf()))?;
    let dims = spec.dimensions()?;
    let names: Vec<GainName> = dims.iter().map(|d| d.name).collect();
    let summary_path = dir.join(SUMMARY_FILE);
    match std::fs::remove_file(&summary_path) {
        Err(e) if e.kind() != std::io::ErrorKind::NotFound => return Err(io(summary_path)(e)),
        _ => {}
    }
    let csv = dir.join(CSV_FILE);
    write_atomic(&csv, csv_text(&names, &outcome.rows).as_bytes())?;
    let mut files = vec![CSV_FILE.to_string()];
    for map in super::heatmap::heatmaps(spec, &dims, &outcome.rows)? {
        write_atomic(&dir.join(&map.file), &map.png)?;
        files.push(map.file);
    }
    files.push(SUMMARY_FILE.to_string());
    let summary = SummaryFile {
        quadbatch_version: env!("CARGO_PKG_VERSION").to_string(),
        spec_file: spec_file.to_string(),
        seed: spec.seed,
        swept_gains: names.iter().map(|n| n.to_string()).collect(),
        run: outcome.info.clone(),
        merged_from,
        best: best_entries(&names, &outcome.rows, spec.output.top.max(1) as usize),
        files,
        spec: spec.clone(),
    };
    let text = serde_json::to_string_pretty(&summary).map_err(|e| Error::Config {
        path: summary_path.clone(),
        message: format!("cannot serialize the summary: {e}"),
    })?;
    write_atomic(&summary_path, (text + "\n").as_bytes())?;
    Ok(summary)
}
