//! `quadbatch.sweep(...)`: a Monte-Carlo gain sweep (or one shard of it) from Python,
//! writing the same folder as `quadbatch sweep` and returning `summary.json` as a dict.

use crate::errors::{to_py, IntoPyResult};
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use quadbatch::sweep::checkpoint::{self, Checkpoint};
use quadbatch::sweep::{self as qsweep, output, RunOptions, Shard, SweepSpec, DEFAULT_MAX_BATCH};
use quadbatch::BackendKind;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// The spec's TOML text and its name: `None` (the built-in spec), a path (`str` naming a
/// file or `os.PathLike`) or TOML text.
fn spec_text(spec: Option<&Bound<'_, PyAny>>) -> PyResult<(String, String)> {
    let Some(spec) = spec else {
        return Ok((qsweep::BUILTIN_SPEC.to_string(), "<built-in>".to_string()));
    };
    let path: Option<PathBuf> = if spec.hasattr("__fspath__")? {
        Some(spec.extract()?)
    } else {
        let text: String = spec.extract().map_err(|_| {
            PyValueError::new_err("`spec` must be TOML text, a path to a spec file, or None (the built-in spec)")
        })?;
        let looks_like_path = !text.contains('\n') && !text.contains('=') && !text.contains('[');
        if looks_like_path {
            Some(PathBuf::from(text))
        } else {
            return Ok((text, "<python>".to_string()));
        }
    };
    let path = path.unwrap_or_default();
    let text = quadbatch::config_file::read_text(&path).py()?;
    Ok((text, path.display().to_string()))
}

/// Runs a sweep (or shard `i` of `n` of it) and writes `gain_sets.csv`, the heat maps and
/// `summary.json` into `out`, like `quadbatch sweep`; returns the summary as a dict.
///
/// `spec`: TOML text, a path to a spec file, or `None` for the built-in spec. The GIL is
/// released while it runs; Ctrl-C stops it after the current batch, keeping a checkpoint
/// (`quadbatch sweep --resume OUT` continues it) and raising `KeyboardInterrupt`.
#[pyfunction]
#[pyo3(signature = (spec = None, out = PathBuf::from("sweep-out"), *, shard = (0, 1), backend = None, max_batch = None, seed = None, force = false))]
#[allow(clippy::too_many_arguments)]
pub fn sweep(
    py: Python<'_>,
    spec: Option<&Bound<'_, PyAny>>,
    out: PathBuf,
    shard: (u32, u32),
    backend: Option<&str>,
    max_batch: Option<usize>,
    seed: Option<u64>,
    force: bool,
) -> PyResult<Py<PyAny>> {
    let (spec_toml, name) = spec_text(spec)?;
    let mut spec = SweepSpec::from_toml(&spec_toml, Path::new(&name)).py()?;
    if let Some(seed) = seed {
        spec.seed = seed;
    }
    spec.validate(Path::new(&name)).py()?;
    let shard = Shard::new(shard.0, shard.1).py()?;
    let backend = match backend {
        None => None,
        Some(b) => Some(BackendKind::from_name(b).ok_or_else(|| {
            PyValueError::new_err(format!(
                "invalid value for `backend`: got {b:?}, expected \"cpu\", \"gpu\" or \"auto\""
            ))
        })?),
    };
    if max_batch == Some(0) {
        return Err(PyValueError::new_err("invalid value for `max_batch`: got 0, expected at least 1 drone"));
    }
    if force {
        checkpoint::clear_out_dir(&out).py()?;
    } else {
        checkpoint::check_out_dir(&out, &spec, shard).py()?;
    }
    std::fs::create_dir_all(&out).map_err(|source| to_py(quadbatch::Error::Io { path: out.clone(), source }))?;
    let opts =
        RunOptions { backend, max_batch: max_batch.unwrap_or(DEFAULT_MAX_BATCH), shard, ..RunOptions::default() };

    let stop = AtomicBool::new(false);
    let mut interrupt: Option<PyErr> = None;
    let result = {
        let (spec, spec_toml, name, out, stop, interrupt) = (&spec, &spec_toml, &name, &out, &stop, &mut interrupt);
        py.detach(move || {
            std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
                let mut last = Instant::now();
                let outcome = qsweep::run_resumable(
                    spec,
                    &opts,
                    stop,
                    None,
                    |_| {
                        // Between engine calls: let Python's signal handlers run (Ctrl-C).
                        if last.elapsed() > Duration::from_millis(100) {
                            last = Instant::now();
                            if let Err(e) = Python::attach(|py| py.check_signals()) {
                                stop.store(true, Ordering::SeqCst);
                                *interrupt = Some(e);
                            }
                        }
                    },
                    |so_far| Checkpoint::new(spec, spec_toml, name, backend, so_far)?.write(out),
                )?;
                let summary = output::write(out, spec, name, &outcome, Vec::new())?;
                if outcome.info.partial {
                    Checkpoint::new(spec, spec_toml, name, backend, &outcome)?.write(out)?;
                } else {
                    Checkpoint::remove(out)?;
                }
                let stopped_by = outcome.info.stopped_by.clone();
                let json = serde_json::to_string(&summary)
                    .map_err(|e| quadbatch::Error::invalid("summary", e, "a summary that serializes to JSON"))?;
                Ok::<_, quadbatch::Error>((json, stopped_by))
            }))
        })
    };
    let (json, stopped_by) =
        result.map_err(|_| PyRuntimeError::new_err("internal error in quadbatch: the sweep panicked"))?.py()?;
    if let Some(e) = interrupt {
        return Err(e);
    }
    if let Some(error) = stopped_by {
        return Err(PyRuntimeError::new_err(format!(
            "{error}; the results so far are in {} (marked partial); `quadbatch sweep --resume {}` continues",
            out.display(),
            out.display()
        )));
    }
    let json_mod = py.import("json")?;
    Ok(json_mod.call_method1("loads", (json,))?.unbind())
}
