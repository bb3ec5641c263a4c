//! The batch: per-drone parameters ([`PerDrone`]), SoA state, status and metrics, and
//! the simulation settings.

mod config;
mod per_drone;
mod state;
pub(crate) mod stats;

pub use config::{ControllerKind, FeedForward, RandomDisturbance, SimConfig};
pub use per_drone::PerDrone;
pub use state::{InitialState, Metrics, QuadState, Status, STATE_BYTES_PER_DRONE};
