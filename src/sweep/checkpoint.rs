//! `checkpoint.json` in a sweep's output folder: the per-gain-set results of the batches
//! completed so far, rewritten atomically after every batch, so that an interrupted
//! sweep (Ctrl-C, SIGKILL, a lost device) continues where it stopped
//! ([`run_resumable`](super::run_resumable)) and ends with the same `gain_sets.csv` an
//! uninterrupted run writes.
//!
//! The spec is kept as the TOML text it was read from (and the seed it ran with), so the
//! resumed run parses exactly the spec the interrupted one did; the rows are kept as
//! `gain_sets.csv` text, which reads back to the same bits.

use super::gains::GainName;
use super::merge::read_summary;
use super::output::{csv_text, parse_csv, write_atomic, SUMMARY_FILE};
use super::run::{RunInfo, SweepOutcome};
use super::spec::SweepSpec;
use crate::error::{Error, Result};
use crate::sim::BackendKind;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// File name of the checkpoint in the output folder.
pub const CHECKPOINT_FILE: &str = "checkpoint.json";

/// What `checkpoint.json` holds.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Checkpoint {
    /// Version of quadbatch that wrote it (a resume needs the same).
    pub quadbatch_version: String,
    /// The spec file as given, or `<built-in>`.
    pub spec_file: String,
    /// The spec's TOML text.
    pub spec_toml: String,
    /// The seed it ran with (the spec's, or the one given on the command line).
    pub seed: u64,
    /// The backend asked for instead of the spec's (`--backend`), if any.
    #[serde(default)]
    pub backend: Option<BackendKind>,
    /// How the run stood after its last completed batch.
    pub run: RunInfo,
    /// The completed gain sets, as `gain_sets.csv` text.
    pub rows_csv: String,
}

impl Checkpoint {
    /// The checkpoint of `outcome`, a run of `spec` (parsed from `spec_toml`) on
    /// `backend` (`None`: the spec's).
    pub fn new(
        spec: &SweepSpec,
        spec_toml: &str,
        spec_file: &str,
        backend: Option<BackendKind>,
        outcome: &SweepOutcome,
    ) -> Result<Checkpoint> {
        let names: Vec<GainName> = spec.dimensions()?.iter().map(|d| d.name).collect();
        Ok(Checkpoint {
            quadbatch_version: env!("CARGO_PKG_VERSION").to_string(),
            spec_file: spec_file.to_string(),
            spec_toml: spec_toml.to_string(),
            seed: spec.seed,
            backend,
            run: outcome.info.clone(),
            rows_csv: csv_text(&names, &outcome.rows),
        })
    }

    /// Writes it into `dir` atomically.
    pub fn write(&self, dir: &Path) -> Result<()> {
        let path = dir.join(CHECKPOINT_FILE);
        let text = serde_json::to_string(self).map_err(|e| Error::Config {
            path: path.clone(),
            message: format!("cannot serialize the checkpoint: {e}"),
        })?;
        write_atomic(&path, text.as_bytes())
    }

    /// Reads the checkpoint in `dir`, `None` if there is none.
    pub fn read(dir: &Path) -> Result<Option<Checkpoint>> {
        let path = dir.join(CHECKPOINT_FILE);
        let text = match std::fs::read_to_string(&path) {
            Ok(t) => t,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
            Err(source) => return Err(Error::Io { path, source }),
        };
        let c: Checkpoint = serde_json::from_str(&text)
            .map_err(|e| Error::Config { path: path.clone(), message: format!("not a sweep checkpoint: {e}") })?;
        if c.quadbatch_version != env!("CARGO_PKG_VERSION") {
            return Err(Error::Config {
                path,
                message: format!(
                    "written by quadbatch {}, this is {}: rerun the sweep",
                    c.quadbatch_version,
                    env!("CARGO_PKG_VERSION")
                ),
            });
        }
        Ok(Some(c))
    }

    /// The spec it ran (its TOML text parsed again, with its seed).
    pub fn spec(&self) -> Result<SweepSpec> {
        let mut spec = SweepSpec::from_toml(&self.spec_toml, Path::new(&self.spec_file))?;
        spec.seed = self.seed;
        Ok(spec)
    }

    /// The completed batches' results, to resume from.
    pub fn outcome(&self, dir: &Path, spec: &SweepSpec) -> Result<SweepOutcome> {
        let rows = parse_csv(&self.rows_csv, &dir.join(CHECKPOINT_FILE), spec)?;
        Ok(SweepOutcome { rows, info: self.run.clone() })
    }

    /// Removes the checkpoint in `dir` (none is fine).
    pub fn remove(dir: &Path) -> Result<()> {
        let path = dir.join(CHECKPOINT_FILE);
        match std::fs::remove_file(&path) {
            Err(e) if e.kind() != std::io::ErrorKind::NotFound => Err(Error::Io { path, source: e }),
            _ => Ok(()),
        }
    }
}

/// The spec as `summary.json` and checkpoints compare it: through its JSON form, so a
/// spec read back from a file and one parsed from TOML compare alike.
fn normalized(spec: &SweepSpec) -> Option<serde_json::Value> {
    serde_json::to_value(spec).ok()
}

/// Checks that the output folder `dir` holds no other sweep's results: a `summary.json`
/// or checkpoint of another spec, seed or shard is refused with an error that names the
/// folder and what is in it. A previous result of this same sweep may be overwritten.
pub fn check_out_dir(dir: &Path, spec: &SweepSpec, shard: super::Shard) -> Result<()> {
    let ours = normalized(spec);
    let refuse = |what: String| Error::Config {
        path: dir.to_path_buf(),
        message: format!("holds {what}; choose another --out, or pass --force to replace it"),
    };
    if dir.join(SUMMARY_FILE).exists() {
        let s = read_summary(dir).map_err(|e| refuse(format!("a summary.json that is not this sweep's ({e})")))?;
        if normalized(&s.spec) != ours || !s.merged_from.is_empty() || s.run.shard != shard {
            return Err(refuse(format!(
                "the results of another sweep (spec {}, seed {}, {}shard {}, {} of {} gain sets)",
                s.spec_file,
                s.seed,
                if s.merged_from.is_empty() { "" } else { "merged, " },
                s.run.shard,
                s.run.gain_sets_done,
                s.run.gain_sets_total
            )));
        }
    }
    if let Some(c) = Checkpoint::read(dir).map_err(|e| refuse(format!("an unreadable checkpoint ({e})")))? {
        let theirs = c.spec().ok();
        if theirs.as_ref().and_then(normalized) != ours || c.run.shard != shard {
            return Err(refuse(format!(
                "the checkpoint of another, interrupted sweep (spec {}, seed {}, shard {}, {} of {} gain sets done)",
                c.spec_file,
                c.seed,
                c.run.shard,
                c.run.gain_sets_done,
                c.run.gain_set_range[1] - c.run.gain_set_range[0]
            )));
        }
    }
    Ok(())
}

/// Removes what a previous sweep wrote into `dir` (its summary, the files it lists and
/// its checkpoint), for `--force`.
pub fn clear_out_dir(dir: &Path) -> Result<()> {
    let mut files: Vec<PathBuf> = vec![dir.join(SUMMARY_FILE), dir.join(CHECKPOINT_FILE)];
    if let Ok(s) = read_summary(dir) {
        files.extend(s.files.iter().filter(|f| !f.contains('/') && !f.contains("..")).map(|f| dir.join(f)));
    }
    for path in files {
        match std::fs::remove_file(&path) {
            Err(e) if e.kind() != std::io::ErrorKind::NotFound => return Err(Error::Io { path, source: e }),
            _ => {}
        }
    }
    Ok(())
}
