//! Running a scenario to its end.

use super::report::RunSummary;
use super::schema::{Scenario, VehicleKind};
use crate::error::Result;
use crate::sim::{SimBuilder, Vehicle};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Runs a scenario to its end, stepping in calls of at most `chunk` steps (the callback
/// sees the progress after each), and summarizes it. A planar scenario
/// (`vehicle.kind = "planar"`) runs a [`PlanarSim`](crate::planar::PlanarSim) and is
/// summarized the same way. The trajectory is solved once; an LQR design or trajectory
/// that fails is an error naming its key.
pub fn run_scenario(
    scenario: &Scenario,
    name: PathBuf,
    chunk: u32,
    mut progress: impl FnMut(u64, u64),
) -> Result<RunSummary> {
    // Before anything per drone is allocated (the initial states come first).
    scenario.check_memory(&name)?;
    let trajectory = scenario.trajectory()?;
    let total = scenario.steps_with(trajectory.as_ref());
    match scenario.vehicle_kind() {
        VehicleKind::Quadrotor => fly(scenario.builder_with(trajectory)?, name, total, chunk, &mut progress),
        VehicleKind::Planar => fly(scenario.planar_builder_with(trajectory)?, name, total, chunk, &mut progress),
    }
}

impl Scenario {
    /// Checks that the scenario's batch fits in the host memory available now (its
    /// constants counted per drone); `name` names the scenario in the
    /// [`Error::OutOfMemory`](crate::Error::OutOfMemory) that says what it needs and what
    /// there is. [`run_scenario`] calls it before anything per drone is allocated.
    pub fn check_memory(&self, name: &Path) -> Result<()> {
        crate::memory::check_host(
            &format!("{}: drones = {}", name.display(), self.drones),
            self.drones as u64,
            &self.vehicle_kind().footprint(self.lqr.is_some()),
        )
    }
}

/// Builds the batch, flies it `total` steps (see [`step_to_end`]) and summarizes it.
fn fly<V: Vehicle>(
    builder: SimBuilder<V>,
    name: PathBuf,
    total: u64,
    chunk: u32,
    progress: &mut impl FnMut(u64, u64),
) -> Result<RunSummary> {
    let mut sim = builder.build()?;
    let wall = step_to_end(total, chunk, progress, |k| sim.step(k))?;
    Ok(RunSummary::new(name, &sim, wall))
}

/// Takes `total` steps with `step`, at most `chunk` per call, reporting the progress
/// after each; returns the wall-clock time of the stepping (s).
fn step_to_end(
    total: u64,
    chunk: u32,
    progress: &mut impl FnMut(u64, u64),
    mut step: impl FnMut(u32) -> Result<()>,
) -> Result<f64> {
    let start = Instant::now();
    let mut done = 0u64;
    while done < total {
        let k = (total - done).min(chunk.max(1) as u64) as u32;
        step(k)?;
        done += k as u64;
        progress(done, total);
    }
    Ok(start.elapsed().as_secs_f64())
}
