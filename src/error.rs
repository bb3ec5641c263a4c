//! The library's one error type.

use std::path::PathBuf;

/// Everything that can go wrong in the library. Each variant carries the input that
/// caused it, so a message can name the field and what was expected.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// A physical parameter, gain or setting is outside its allowed range.
    #[error("invalid value for `{field}`: got {value}, expected {expected}")]
    InvalidValue {
        /// Dotted path of the field, e.g. `params.mass` or `gains[3].kp_pos[0]`.
        field: String,
        /// The offending value, as text.
        value: String,
        /// What would have been accepted.
        expected: String,
    },
    /// A [`PerDrone`](crate::PerDrone) has neither 1 value nor one per drone.
    #[error("`{field}` has {got} values; expected 1 (shared) or {drones} (one per drone)")]
    PerDroneLength {
        /// Name of the per-drone field.
        field: String,
        /// Number of values given.
        got: usize,
        /// Number of drones in the batch.
        drones: usize,
    },
    /// An array passed in (initial states, actions, …) has the wrong length.
    #[error("`{field}` has length {got}; expected {expected}")]
    Length {
        /// Name of the array.
        field: String,
        /// Its length.
        got: usize,
        /// The length required.
        expected: usize,
    },
    /// The rotor layout gives a mixer matrix that cannot be inverted.
    #[error("rotor layout of `{field}` gives a singular actuation matrix (|det B| = {det:e}); rotors must span thrust, roll, pitch and yaw")]
    SingularMixer {
        /// Which parameter set.
        field: String,
        /// Determinant of the actuation matrix.
        det: f64,
    },
    /// A configuration file could not be read or parsed.
    #[error("config `{path}`: {message}")]
    Config {
        /// The file (or `<built-in>`).
        path: PathBuf,
        /// What was wrong, naming the key.
        message: String,
    },
    /// Reading or writing a file failed.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The underlying error.
        #[source]
        source: std::io::Error,
    },
    /// A controller design (LQR, pole placement) has no valid solution.
    #[error("{method}: {message}")]
    Design {
        /// The design method, e.g. `lqr`.
        method: String,
        /// Why it failed.
        message: String,
    },
    /// A compute backend could not be created or failed during a run.
    #[error("backend `{backend}`: {message}")]
    Backend {
        /// Which backend.
        backend: String,
        /// What happened.
        message: String,
    },
    /// A batch does not fit in the memory there is (checked before allocating, or an
    /// allocation that failed).
    #[error(
        "{request}: needs {} of {resource}, but {} is available ({hint})",
        crate::memory::human(*need_bytes),
        crate::memory::human(*available_bytes)
    )]
    OutOfMemory {
        /// What asked for it, e.g. `scenario drones = 100000000000`.
        request: String,
        /// Which memory: `host memory` or a GPU limit.
        resource: String,
        /// Bytes needed.
        need_bytes: u64,
        /// Bytes available (0 if unknown).
        available_bytes: u64,
        /// Bytes per drone and how many would fit.
        hint: String,
    },
}

/// `Result` with this crate's [`Error`].
pub type Result<T, E = Error> = std::result::Result<T, E>;

impl Error {
    /// Shorthand for [`Error::InvalidValue`].
    pub fn invalid(field: impl Into<String>, value: impl std::fmt::Display, expected: impl Into<String>) -> Self {
        Error::InvalidValue { field: field.into(), value: value.to_string(), expected: expected.into() }
    }
}

/// Checks that `value` is finite and `> 0`.
pub(crate) fn check_positive(field: impl std::fmt::Display, value: f32) -> Result<()> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(Error::invalid(field.to_string(), value, "a finite number > 0"))
    }
}

/// Checks that `value` is finite and `>= 0`.
pub(crate) fn check_non_negative(field: impl std::fmt::Display, value: f32) -> Result<()> {
    if value.is_finite() && value >= 0.0 {
        Ok(())
    } else {
        Err(Error::invalid(field.to_string(), value, "a finite number >= 0"))
    }
}

/// Checks that `value` is finite.
pub(crate) fn check_finite(field: impl std::fmt::Display, value: f32) -> Result<()> {
    if value.is_finite() {
        Ok(())
    } else {
        Err(Error::invalid(field.to_string(), value, "a finite number"))
    }
}
