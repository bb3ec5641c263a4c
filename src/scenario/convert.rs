//! Validation of a [`Scenario`] and its conversion into the builders of both vehicles:
//! the quadrotor's [`SimBuilder`] and the planar drone's [`PlanarSimBuilder`]. Every
//! error names the scenario key it comes from, and the trajectory is solved once per
//! builder.

use super::schema::{GainOverrides, Scenario, TrajectorySpec, VehicleKind};
use crate::batch::{ControllerKind, InitialState, PerDrone, SimConfig};
use crate::control::lqr::LqrGain;
use crate::control::Gains;
use crate::error::{check_non_negative, check_positive, Error, Result};
use crate::model::presets::Preset;
use crate::model::{QuadParams, RotorLayout};
use crate::planar::{
    PlanarGains, PlanarInitialState, PlanarParams, PlanarPreset, PlanarReference, PlanarSim, PlanarSimBuilder,
};
use crate::rng::uniform_range;
use crate::trajectory::{min_snap, Boundary, Trajectory};
use crate::{Sim, SimBuilder};
use std::path::Path;

impl TrajectorySpec {
    /// Solves the trajectory on the host.
    pub fn build(&self) -> Result<Trajectory> {
        let prefix = |e: Error| match e {
            Error::InvalidValue { field, value, expected } => {
                Error::InvalidValue { field: format!("trajectory.{field}"), value, expected }
            }
            Error::Length { field, got, expected } => {
                Error::Length { field: format!("trajectory.{field}"), got, expected }
            }
            other => other,
        };
        let positive = |name: &str, x: f64| {
            if x.is_finite() && x > 0.0 {
                Ok(())
            } else {
                Err(Error::invalid(format!("trajectory.{name}"), x, "a finite value > 0"))
            }
        };
        match *self {
            TrajectorySpec::Figure8 { center, a, b, period, laps } => {
                positive("a", a)?;
                positive("b", b)?;
                Trajectory::figure8(center, a, b, period, laps).map_err(prefix)
            }
            TrajectorySpec::Circle { center, radius, period, laps } => {
                positive("radius", radius)?;
                Trajectory::circle(center, radius, period, laps).map_err(prefix)
            }
            TrajectorySpec::Lemniscate { center, a, period, laps } => {
                positive("a", a)?;
                Trajectory::lemniscate(center, a, period, laps).map_err(prefix)
            }
            TrajectorySpec::Waypoints { ref points, ref times } => {
                if times.len() != points.len() {
                    return Err(Error::Length {
                        field: "trajectory.times".into(),
                        got: times.len(),
                        expected: points.len(),
                    });
                }
                if times.first().is_some_and(|&t| t != 0.0) {
                    return Err(Error::invalid("trajectory.times[0]", times[0], "0 (the start)"));
                }
                let durations: Vec<f64> = times.windows(2).map(|w| w[1] - w[0]).collect();
                let traj = min_snap(points, &durations, Boundary::Rest, Boundary::Rest).map_err(|e| match e {
                    Error::InvalidValue { field, value, expected } if field.starts_with("durations[") => {
                        let i: usize = field["durations[".len()..field.len() - 1].parse().unwrap_or(0);
                        Error::InvalidValue { field: format!("trajectory.times[{}]", i + 1), value, expected }
                    }
                    Error::InvalidValue { field, value, expected } if field.starts_with("waypoints") => {
                        Error::InvalidValue {
                            field: format!("trajectory.points{}", &field["waypoints".len()..]),
                            value,
                            expected,
                        }
                    }
                    other => prefix(other),
                })?;
                Trajectory::from_min_snap(&traj).map_err(prefix)
            }
        }
    }
}

impl Scenario {
    /// Checks what the TOML types do not; every error is an [`Error::Config`] naming
    /// `path` and the key.
    pub fn validate(&self, path: &Path) -> Result<()> {
        let wrap = |e: Error| Error::Config { path: path.to_path_buf(), message: e.to_string() };
        if self.drones == 0 {
            return Err(wrap(Error::invalid("drones", 0, "at least 1")));
        }
        if let Some(d) = self.sim.duration {
            check_positive("sim.duration", d).map_err(wrap)?;
        }
        if let Some(t) = &self.trajectory {
            t.build().map_err(wrap)?;
        }
        for k in 0..3 {
            check_non_negative(format_args!("initial.position_spread[{k}]"), self.initial.position_spread[k])
                .map_err(wrap)?;
            check_non_negative(format_args!("initial.velocity_spread[{k}]"), self.initial.velocity_spread[k])
                .map_err(wrap)?;
        }
        check_non_negative("initial.yaw_spread", self.initial.yaw_spread).map_err(wrap)?;
        if self.vehicle_kind() == VehicleKind::Planar {
            return self.validate_planar().map_err(wrap);
        }
        self.params().validate("vehicle").map_err(wrap)?;
        self.gains().validate("gains").map_err(wrap)?;
        self.config().validate().map_err(wrap)?;
        self.setpoint.validate("setpoint").map_err(wrap)?;
        self.lqr_gain().map_err(wrap)?;
        Ok(())
    }

    /// The checks of a planar scenario (after the common ones of [`Scenario::validate`]).
    fn validate_planar(&self) -> Result<()> {
        let not_planar = |field: &str, why: &str| {
            Error::invalid(field, "given", format!("absent for vehicle.kind = \"planar\" ({why})"))
        };
        self.planar_params()?.validate("vehicle")?;
        self.planar_gains()?.validate("gains")?;
        let planar_plane = "0 for the planar drone (its plane is x–y)";
        if self.initial.position_spread[2] != 0.0 {
            return Err(Error::invalid("initial.position_spread[2]", self.initial.position_spread[2], planar_plane));
        }
        if self.initial.velocity_spread[2] != 0.0 {
            return Err(Error::invalid("initial.velocity_spread[2]", self.initial.velocity_spread[2], planar_plane));
        }
        if self.lqr.is_some() {
            return Err(not_planar("lqr", "the planar batch has no LQR controller yet"));
        }
        self.config().validate()?;
        if self.sim.controller == ControllerKind::Lqr {
            return Err(Error::invalid(
                "sim.controller",
                "lqr",
                "cascaded or direct (the planar batch has no LQR controller yet)",
            ));
        }
        self.setpoint.validate("setpoint")
    }

    /// The vehicle kind (default quadrotor).
    pub fn vehicle_kind(&self) -> VehicleKind {
        self.vehicle.kind.unwrap_or_default()
    }

    /// The batch settings.
    pub fn config(&self) -> SimConfig {
        SimConfig {
            dt: self.sim.dt,
            integrator: self.sim.integrator,
            controller: self.sim.controller,
            ctrl_decimation: self.sim.ctrl_decimation,
            settle_band: self.sim.settle_band,
            ground_z: self.sim.ground_z,
            feedforward: self.sim.feedforward,
            disturbance: self.disturbance,
            ..SimConfig::default()
        }
    }

    /// The trajectory, solved (`None` without a `[trajectory]` table).
    pub fn trajectory(&self) -> Result<Option<Trajectory>> {
        self.trajectory.as_ref().map(|t| t.build()).transpose()
    }

    /// The trajectory when `needed`, else `None` without solving it.
    fn trajectory_if(&self, needed: bool) -> Result<Option<Trajectory>> {
        if needed {
            self.trajectory()
        } else {
            Ok(None)
        }
    }

    /// Simulated duration (s): `sim.duration`, else the trajectory's duration + 1 s, else
    /// 5 s. Solves the trajectory only when `sim.duration` is absent (its error, if any,
    /// is returned).
    pub fn duration(&self) -> Result<f64> {
        Ok(self.duration_with(self.trajectory_if(self.sim.duration.is_none())?.as_ref()))
    }

    /// [`Scenario::duration`] with the trajectory already solved.
    fn duration_with(&self, trajectory: Option<&Trajectory>) -> f64 {
        match (self.sim.duration, trajectory) {
            (Some(d), _) => d as f64,
            (None, Some(t)) => t.duration() + 1.0,
            (None, None) => 5.0,
        }
    }

    /// Number of physics steps in the [`Scenario::duration`].
    pub fn steps(&self) -> Result<u64> {
        Ok(self.steps_with(self.trajectory_if(self.sim.duration.is_none())?.as_ref()))
    }

    /// [`Scenario::steps`] with the trajectory already solved.
    pub(super) fn steps_with(&self, trajectory: Option<&Trajectory>) -> u64 {
        (self.duration_with(trajectory) / self.sim.dt as f64).round().max(1.0) as u64
    }

    /// Nominal start: `initial.position`, else the trajectory's first point, else
    /// `fallback`.
    fn nominal_start(&self, trajectory: Option<&Trajectory>, fallback: [f32; 3]) -> [f32; 3] {
        match (self.initial.position, trajectory) {
            (Some(p), _) => p,
            (None, Some(t)) => t.sample(0.0).pos,
            (None, None) => fallback,
        }
    }

    /// Solves the trajectory if the initial states need its start.
    fn start_trajectory(&self) -> Result<Option<Trajectory>> {
        self.trajectory_if(self.initial.position.is_none())
    }

    /// Drone `drone`'s draw of the uniform spread `± half` from generator stream
    /// `stream` (0 without a spread).
    fn spread(&self, drone: usize, stream: u32, half: f32) -> f32 {
        if half == 0.0 {
            0.0
        } else {
            uniform_range(self.seed, drone as u32, 0, stream, -half, half)
        }
    }

    // -- The quadrotor ------------------------------------------------------------------

    /// The vehicle preset.
    pub fn preset(&self) -> Preset {
        self.vehicle.preset.unwrap_or(Preset::Crazyflie)
    }

    /// Physical parameters: the preset with the overrides applied.
    pub fn params(&self) -> QuadParams {
        let v = &self.vehicle;
        let mut p = self.preset().params();
        macro_rules! set {
            ($($f:ident),*) => { $( if let Some(x) = v.$f { p.$f = x; } )* };
        }
        set!(mass, inertia, thrust_coeff, torque_ratio, thrust_min, thrust_max, tau_up, tau_down, drag);
        if v.layout.is_some() || v.arm_length.is_some() {
            let preset_layout = match self.preset() {
                Preset::Crazyflie => RotorLayout::X,
                Preset::Hummingbird => RotorLayout::Plus,
            };
            let arm = p.rotors[0].position[0].hypot(p.rotors[0].position[1]);
            p = p.with_layout(v.layout.unwrap_or(preset_layout), v.arm_length.unwrap_or(arm));
        }
        p
    }

    /// Gains: the preset's defaults with the overrides applied.
    pub fn gains(&self) -> Gains {
        let o = &self.gains;
        let mut g = self.preset().gains();
        macro_rules! set {
            ($($f:ident),*) => { $( if let Some(x) = o.$f { g.$f = x; } )* };
        }
        set!(kp_pos, kd_pos, ki_pos, i_limit, kp_att, kd_att);
        g
    }

    /// Initial states, drawn from the counter-based generator (stream 0–6), around
    /// `initial.position` (or the trajectory's start when the file gives no position);
    /// solves the trajectory only in the latter case.
    pub fn initial_states(&self) -> Result<Vec<InitialState>> {
        Ok(self.initial_states_with(self.start_trajectory()?.as_ref()))
    }

    /// [`Scenario::initial_states`] with the trajectory already solved.
    fn initial_states_with(&self, trajectory: Option<&Trajectory>) -> Vec<InitialState> {
        let s = &self.initial;
        let nominal = self.nominal_start(trajectory, [0.0, 0.0, 1.0]);
        (0..self.drones)
            .map(|i| {
                let yaw = self.spread(i, 6, s.yaw_spread) as f64;
                InitialState {
                    position: std::array::from_fn(|k| nominal[k] + self.spread(i, k as u32, s.position_spread[k])),
                    velocity: std::array::from_fn(|k| self.spread(i, 3 + k as u32, s.velocity_spread[k])),
                    attitude: [0.0, 0.0, (0.5 * yaw).sin() as f32, (0.5 * yaw).cos() as f32],
                    omega: [0.0; 3],
                }
            })
            .collect()
    }

    /// The LQR gain of `[lqr]`, if given (designed for the scenario's vehicle). A weight
    /// that is not finite, a negative `q_diag[k]` or a non-positive `r_diag[k]` is an
    /// error naming it, as is a wrong number of weights.
    pub fn lqr_gain(&self) -> Result<Option<LqrGain>> {
        let Some(spec) = &self.lqr else { return Ok(None) };
        let weights = |name: &str, w: &[f64], ok: fn(f64) -> bool, expected: &str| match w
            .iter()
            .position(|&x| !(x.is_finite() && ok(x)))
        {
            Some(k) => Err(Error::invalid(format!("lqr.{name}[{k}]"), w[k], expected)),
            None => Ok(()),
        };
        weights("q_diag", &spec.q_diag, |x| x >= 0.0, "a finite weight >= 0 (Q must be positive semidefinite)")?;
        weights("r_diag", &spec.r_diag, |x| x > 0.0, "a finite weight > 0 (R must be positive definite)")?;
        let (gain, _) = LqrGain::design(&self.params(), &spec.q_diag, &spec.r_diag).map_err(|e| match e {
            Error::Length { field, got, expected } => Error::Length { field: format!("lqr.{field}"), got, expected },
            other => other,
        })?;
        Ok(Some(gain))
    }

    /// A builder for this scenario (backend included). Fails with the error, naming its
    /// key, of an LQR design or trajectory that does not solve.
    pub fn builder(&self) -> Result<SimBuilder> {
        self.builder_with(self.trajectory()?)
    }

    /// [`Scenario::builder`] with the trajectory already solved.
    pub(super) fn builder_with(&self, trajectory: Option<Trajectory>) -> Result<SimBuilder> {
        let mut builder = Sim::builder(self.drones)
            .params(self.params())
            .gains(self.gains())
            .config(self.config())
            .setpoints(self.setpoint)
            .initial(PerDrone::each(self.initial_states_with(trajectory.as_ref())))
            .backend(self.backend);
        if let Some(g) = self.lqr_gain()? {
            builder = builder.lqr_gains(g);
        }
        if let Some(t) = trajectory {
            builder = builder.trajectories(t);
        }
        Ok(builder)
    }

    // -- The planar drone ---------------------------------------------------------------

    /// Physical parameters of a planar scenario: the planar preset with the overrides
    /// that apply to it (see [`VehicleKind::Planar`]); an error names an override that
    /// does not apply.
    pub fn planar_params(&self) -> Result<PlanarParams> {
        let v = &self.vehicle;
        let preset = match v.preset.unwrap_or(Preset::Crazyflie) {
            Preset::Crazyflie => PlanarPreset::Crazyflie,
            other => return Err(Error::invalid("vehicle.preset", other.name(), "crazyflie (the only planar preset)")),
        };
        let reject = |field: &str, given: bool| {
            if given {
                Err(Error::invalid(
                    format!("vehicle.{field}"),
                    "given",
                    "absent for vehicle.kind = \"planar\" (not a planar parameter)",
                ))
            } else {
                Ok(())
            }
        };
        reject("inertia", v.inertia.is_some())?;
        reject("layout", v.layout.is_some())?;
        reject("thrust_coeff", v.thrust_coeff.is_some())?;
        reject("torque_ratio", v.torque_ratio.is_some())?;
        reject("drag", v.drag.is_some())?;
        let mut p = preset.params();
        macro_rules! set {
            ($($f:ident),*) => { $( if let Some(x) = v.$f { p.$f = x; } )* };
        }
        set!(mass, thrust_min, thrust_max, tau_up, tau_down);
        if let Some(arm) = v.arm_length {
            p.arm = arm;
        }
        Ok(p)
    }

    /// Gains of a planar scenario: the planar preset's (`[gains]` overrides are not
    /// supported for the planar drone yet, and are an error).
    pub fn planar_gains(&self) -> Result<PlanarGains> {
        if self.gains != GainOverrides::default() {
            return Err(Error::invalid(
                "gains",
                "overrides",
                "absent for vehicle.kind = \"planar\" (the planar preset's gains are used)",
            ));
        }
        Ok(PlanarPreset::Crazyflie.gains())
    }

    /// Initial states of a planar scenario, from the same generator streams as
    /// [`Scenario::initial_states`] (x, y: streams 0, 1; vx, vy: 3, 4; θ: 6, spread
    /// `yaw_spread`), around the x–y of `initial.position`, else of the trajectory's
    /// start, else `(0, 1)`; solves the trajectory only when it gives the start.
    pub fn planar_initial_states(&self) -> Result<Vec<PlanarInitialState>> {
        Ok(self.planar_initial_states_with(self.start_trajectory()?.as_ref()))
    }

    /// [`Scenario::planar_initial_states`] with the trajectory already solved.
    fn planar_initial_states_with(&self, trajectory: Option<&Trajectory>) -> Vec<PlanarInitialState> {
        let s = &self.initial;
        let nominal = self.nominal_start(trajectory, [0.0, 1.0, 0.0]);
        (0..self.drones)
            .map(|i| PlanarInitialState {
                position: std::array::from_fn(|k| nominal[k] + self.spread(i, k as u32, s.position_spread[k])),
                velocity: std::array::from_fn(|k| self.spread(i, 3 + k as u32, s.velocity_spread[k])),
                theta: self.spread(i, 6, s.yaw_spread),
                omega: 0.0,
            })
            .collect()
    }

    /// A planar builder for this scenario (see [`VehicleKind::Planar`]).
    pub fn planar_builder(&self) -> Result<PlanarSimBuilder> {
        self.planar_builder_with(self.trajectory()?)
    }

    /// [`Scenario::planar_builder`] with the trajectory already solved.
    pub(super) fn planar_builder_with(&self, trajectory: Option<Trajectory>) -> Result<PlanarSimBuilder> {
        let p = self.setpoint;
        let builder = PlanarSim::builder(self.drones)
            .backend(self.backend)
            .params(self.planar_params()?)
            .gains(self.planar_gains()?)
            .config(self.config())
            .setpoints(PlanarReference {
                pos: [p.position[0], p.position[1]],
                vel: [p.velocity[0], p.velocity[1]],
                acc: [p.acceleration[0], p.acceleration[1]],
                ..Default::default()
            })
            .initial(PerDrone::each(self.planar_initial_states_with(trajectory.as_ref())));
        Ok(match trajectory {
            Some(t) => builder.trajectories(t),
            None => builder,
        })
    }
}
