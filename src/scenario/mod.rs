//! Scenarios: a TOML description of a run (vehicle, gains, settings, initial spread,
//! setpoint, trajectory), validated into a [`SimBuilder`](crate::SimBuilder) or a
//! [`PlanarSimBuilder`](crate::planar::PlanarSimBuilder), run to its end by
//! [`run_scenario`], and the [`RunSummary`] of the finished run.
//!
//! By job: the file's tables and their defaults (`schema`), validation and conversion
//! into the builders of both vehicles (`convert`), the run loop (`run`) and the summary
//! (`report`).

mod convert;
mod report;
mod run;
mod schema;

pub use report::{Percentiles, RunSummary};
pub use run::run_scenario;
pub use schema::{GainOverrides, InitialSpec, LqrSpec, Scenario, SimSpec, TrajectorySpec, VehicleKind, VehicleSpec};
