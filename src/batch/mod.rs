//! The batch: per-drone parameters ([`PerDrone`]), SoA state, status and metrics, the
//! simulation settings, the vehicle-independent [`Batch`] (constants apart from data,
//! each versioned) and the per-gain-set reduction ([`reduce`]).

mod column;
mod config;
mod per_drone;
pub mod reduce;
mod rows;
mod state;
pub(crate) mod stats;
mod vehicle;

pub use column::Column;
pub use config::{ControllerKind, FeedForward, RandomDisturbance, SimConfig};
pub(crate) use per_drone::of_drone;
pub use per_drone::PerDrone;
pub use rows::{RowEdit, RowEdits};
pub use state::{InitialState, Metrics, QuadState, Status, METRIC_FLOATS, STATE_BYTES_PER_DRONE};
pub use vehicle::{gust_start, Batch, BatchVehicle, TrajTables, Versions};

/// A value the builder validates before a batch is laid out; `field` names it in errors.
pub trait Validate {
    /// Checks the value; errors name `field` (e.g. `gains[3].kp_pos`).
    fn validate(&self, field: &str) -> crate::error::Result<()>;
}

/// Implements [`Validate`] for types with an inherent `validate(&self, &str)`.
macro_rules! impl_validate {
    ($($ty:ty),* $(,)?) => {$(
        impl $crate::batch::Validate for $ty {
            fn validate(&self, field: &str) -> $crate::error::Result<()> {
                <$ty>::validate(self, field)
            }
        }
    )*};
}
pub(crate) use impl_validate;
