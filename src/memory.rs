//! Memory preflight: how many bytes a batch of N drones needs, how many the machine has,
//! and a typed [`Error::OutOfMemory`] instead of an allocation abort when it does not fit.
//!
//! The sizes come from the real types (`std::mem::size_of` of one drone's state,
//! metrics, status and per-drone constants), so they follow the types when those change;
//! each vehicle module states its own ([`Footprint::new`] adds what every vehicle has).
//! What is available is read from `/proc/meminfo` (`MemAvailable`) on Linux; elsewhere it
//! is unknown and the host check passes.
//!
//! ```
//! use quadbatch::memory::{check_host, Footprint};
//! // 200 bytes of state and 1 KiB of constants per drone (each vehicle module has a
//! // `footprint` function giving its own sizes).
//! let need = Footprint::new(200, 1024, true);
//! assert_eq!(need.constants, 1024);
//! assert_eq!(Footprint::new(200, 1024, false).constants, 0);
//! // A thousand drones fit anywhere quadbatch runs.
//! check_host("1000 drones", 1000, &need)?;
//! // 10^11 drones do not: an error naming the need and what is available.
//! if quadbatch::memory::available_bytes().is_some() {
//!     assert!(check_host("10^11 drones", 100_000_000_000, &need).is_err());
//! }
//! # Ok::<(), quadbatch::Error>(())
//! ```

use crate::batch::Metrics;
use crate::error::{Error, Result};
use std::mem::size_of;

/// Bytes per drone of a batch, by part (what the builder holds and what the batch
/// allocates while it is built: both are alive at once).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Footprint {
    /// SoA state, metrics and status: always one per drone.
    pub state: u64,
    /// Per-drone constants (parameters, gains, references, initial states, disturbances
    /// and their derived step constants) when each drone has its own; 0 when shared.
    pub constants: u64,
}

impl Footprint {
    /// The footprint of a vehicle's batch from what one drone of it takes:
    /// `state_bytes` of SoA state and `constant_bytes` of per-drone constants (counted
    /// when `per_drone`, the constants being given per drone; 0 when they are shared).
    /// The metrics and the status word, the same for every vehicle, are added here.
    /// Each vehicle supplies its own sizes ([`quadrotor::footprint`](crate::quadrotor::footprint),
    /// [`planar::footprint`](crate::planar::footprint)).
    pub const fn new(state_bytes: usize, constant_bytes: usize, per_drone: bool) -> Footprint {
        let state = state_bytes + size_of::<Metrics<f32>>() + size_of::<u32>();
        Footprint { state: state as u64, constants: if per_drone { constant_bytes as u64 } else { 0 } }
    }

    /// Bytes per drone.
    pub fn per_drone(&self) -> u64 {
        self.state + self.constants
    }

    /// Bytes for `drones` drones (saturating: a count that overflows needs "everything").
    pub fn bytes(&self, drones: u64) -> u64 {
        drones.saturating_mul(self.per_drone())
    }

    /// Most drones that fit in `bytes`.
    pub fn drones_fitting(&self, bytes: u64) -> u64 {
        bytes / self.per_drone().max(1)
    }
}

/// Host memory available to a new allocation (bytes), if this platform says: Linux's
/// `MemAvailable`; `None` elsewhere or if it cannot be read.
pub fn available_bytes() -> Option<u64> {
    let text = std::fs::read_to_string("/proc/meminfo").ok()?;
    parse_meminfo(&text)
}

/// `MemAvailable` (kB in the file) of a `/proc/meminfo` text, in bytes.
pub fn parse_meminfo(text: &str) -> Option<u64> {
    let line = text.lines().find(|l| l.starts_with("MemAvailable:"))?;
    let mut words = line["MemAvailable:".len()..].split_whitespace();
    let value: u64 = words.next()?.parse().ok()?;
    let scale = match words.next() {
        Some("kB") | None => 1024,
        Some("B") => 1,
        Some(_) => return None,
    };
    value.checked_mul(scale)
}

/// Bytes as text with a binary unit, e.g. `5.2 TiB`.
pub fn human(bytes: u64) -> String {
    const UNITS: [&str; 6] = ["B", "KiB", "MiB", "GiB", "TiB", "PiB"];
    let mut x = bytes as f64;
    let mut u = 0;
    while x >= 1024.0 && u < UNITS.len() - 1 {
        x /= 1024.0;
        u += 1;
    }
    if u == 0 {
        format!("{bytes} B")
    } else {
        format!("{x:.1} {}", UNITS[u])
    }
}

/// Checks that `drones` drones of `footprint` fit in the host memory available now;
/// `request` names what asked (e.g. `scenario drones = 100000000000`). Passes when what
/// is available is unknown.
pub fn check_host(request: &str, drones: u64, footprint: &Footprint) -> Result<()> {
    check_against(request, drones, footprint, available_bytes())
}

/// [`check_host`] against a given amount available (`None`: unknown, passes).
pub fn check_against(request: &str, drones: u64, footprint: &Footprint, available: Option<u64>) -> Result<()> {
    let need = footprint.bytes(drones);
    match available {
        Some(avail) if need > avail => Err(Error::OutOfMemory {
            request: request.to_string(),
            resource: "host memory".into(),
            need_bytes: need,
            available_bytes: avail,
            hint: format!(
                "{} bytes per drone; at most {} drones fit",
                footprint.per_drone(),
                footprint.drones_fitting(avail)
            ),
        }),
        _ => Ok(()),
    }
}

/// Checks a GPU batch against the device's largest buffer: `buffer_bytes_per_drone` is
/// the size per drone of the largest buffer the backend allocates (e.g. the state slab),
/// `max_buffer_size` the adapter's `limits().max_buffer_size`.
pub fn check_device_buffer(
    request: &str,
    drones: u64,
    buffer_bytes_per_drone: u64,
    max_buffer_size: u64,
) -> Result<()> {
    let need = drones.saturating_mul(buffer_bytes_per_drone);
    if need > max_buffer_size {
        return Err(Error::OutOfMemory {
            request: request.to_string(),
            resource: "GPU buffer (the adapter's max_buffer_size)".into(),
            need_bytes: need,
            available_bytes: max_buffer_size,
            hint: format!(
                "{buffer_bytes_per_drone} bytes per drone in the largest buffer; at most {} drones fit",
                max_buffer_size / buffer_bytes_per_drone.max(1)
            ),
        });
    }
    Ok(())
}

/// A vector of `len` copies of `value`, or [`Error::OutOfMemory`] if the allocation
/// fails (instead of aborting the process).
pub fn try_vec<T: Clone>(what: &str, len: usize, value: T) -> Result<Vec<T>> {
    let mut v = Vec::new();
    try_reserve(what, &mut v, len)?;
    v.resize(len, value);
    Ok(v)
}

/// Reserves room for `additional` more elements in `v`, or [`Error::OutOfMemory`].
pub fn try_reserve<T>(what: &str, v: &mut Vec<T>, additional: usize) -> Result<()> {
    v.try_reserve_exact(additional).map_err(|_| Error::OutOfMemory {
        request: what.to_string(),
        resource: "host memory".into(),
        need_bytes: (additional as u64).saturating_mul(size_of::<T>() as u64),
        available_bytes: available_bytes().unwrap_or(0),
        hint: "the allocation failed".into(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn meminfo_parses_and_footprints_scale() {
        let text = "MemTotal:       24000000 kB\nMemFree: 1 kB\nMemAvailable:   20000000 kB\n";
        assert_eq!(parse_meminfo(text), Some(20_000_000 * 1024));
        assert_eq!(parse_meminfo("MemTotal: 5 kB\n"), None);
        let f = Footprint::new(100, 1000, true);
        // The metrics' floats and the status word.
        let common = 4 * (crate::batch::METRIC_FLOATS as u64 + 1);
        assert_eq!((f.state, f.constants, f.per_drone()), (100 + common, 1000, 1100 + common));
        assert_eq!(Footprint::new(100, 1000, false).per_drone(), 100 + common);
        assert_eq!(f.bytes(u64::MAX), u64::MAX);
        let err = check_against("x", 1000, &f, Some(999 * f.per_drone())).unwrap_err();
        assert!(err.to_string().contains("at most 999 drones fit"), "{err}");
        check_against("x", 1000, &f, Some(1000 * f.per_drone())).unwrap();
        check_against("x", u64::MAX, &f, None).unwrap();
        assert_eq!(human(5 * 1024 * 1024 * 1024 * 1024 + 1), "5.0 TiB");
        assert!(check_device_buffer("x", 10, 100, 999).is_err());
        assert!(try_vec("huge", usize::MAX / 2, 0u64).is_err());
    }
}
