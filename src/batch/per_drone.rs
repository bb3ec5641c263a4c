//! [`PerDrone<T>`]: one value shared by every drone, or one value per drone.

use crate::error::{Error, Result};

/// Drone `i`'s value of a per-drone array of 1 (shared) or N values, as `values[i % len]`
/// reads it, without the division: what the hot per-drone host loops use.
#[inline]
pub(crate) fn of_drone<T>(values: &[T], i: usize) -> &T {
    if values.len() == 1 {
        &values[0]
    } else {
        &values[i]
    }
}

/// A per-drone quantity: either one value for all drones (length 1) or exactly one value
/// per drone (length N). Both backends read drone `i`'s value as `values[i % len]`, so a
/// gain sweep is a gains buffer of length N and domain randomization a params buffer of
/// length N.
#[derive(Clone, Debug, PartialEq)]
pub struct PerDrone<T>(Vec<T>);

impl<T> PerDrone<T> {
    /// One value shared by every drone.
    pub fn shared(value: T) -> Self {
        PerDrone(vec![value])
    }

    /// One value per drone (checked against the batch size when the batch is built).
    pub fn each(values: Vec<T>) -> Self {
        PerDrone(values)
    }

    /// The stored values (1 or N).
    pub fn values(&self) -> &[T] {
        &self.0
    }

    /// Number of stored values.
    pub fn len(&self) -> usize {
        self.0.len()
    }

    /// True if no value is stored (never valid in a batch).
    pub fn is_empty(&self) -> bool {
        self.0.is_empty()
    }

    /// The value for drone `i` (`values[i % len]`); `None` if empty.
    pub fn get(&self, i: usize) -> Option<&T> {
        if self.0.is_empty() {
            None
        } else {
            self.0.get(i % self.0.len())
        }
    }

    /// Checks that the length is 1 or `drones`.
    pub fn check_len(&self, field: &str, drones: usize) -> Result<()> {
        if self.0.len() == 1 || self.0.len() == drones {
            Ok(())
        } else {
            Err(Error::PerDroneLength { field: field.to_string(), got: self.0.len(), drones })
        }
    }

    /// Applies `f` to every stored value (keeping the shared/per-drone shape), naming
    /// each element `field[k]` (or `field` when shared) for errors.
    pub fn try_map<U>(&self, field: &str, mut f: impl FnMut(&T, &str) -> Result<U>) -> Result<PerDrone<U>> {
        let shared = self.0.len() == 1;
        let out = self
            .0
            .iter()
            .enumerate()
            .map(|(k, v)| if shared { f(v, field) } else { f(v, &format!("{field}[{k}]")) })
            .collect::<Result<Vec<U>>>()?;
        Ok(PerDrone(out))
    }

    /// Consumes the wrapper, returning the values.
    pub fn into_values(self) -> Vec<T> {
        self.0
    }
}

impl<T> From<T> for PerDrone<T> {
    fn from(value: T) -> Self {
        PerDrone::shared(value)
    }
}

impl<T> From<Vec<T>> for PerDrone<T> {
    fn from(values: Vec<T>) -> Self {
        PerDrone::each(values)
    }
}
