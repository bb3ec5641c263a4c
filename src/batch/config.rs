//! [`SimConfig`]: time step, integrator, control rate and the status thresholds.

use crate::error::{check_non_negative, check_positive, Error, Result};
use crate::model::Integrator;
use serde::{Deserialize, Serialize};

/// Which controller computes the rotor commands; fixed for a batch.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ControllerKind {
    /// The cascaded position/attitude controller (attitude loop on SO(3): Lee, Leok &
    /// McClamroch 2010).
    #[default]
    Cascaded,
    /// Linear-quadratic regulator about hover, one gain matrix per drone.
    Lqr,
    /// No controller: rotors follow the commands set with
    /// [`Sim::set_rotor_thrusts`](crate::Sim::set_rotor_thrusts) (e.g. a learning policy's
    /// actions), held until changed.
    Direct,
    /// Collective thrust and body rates (CTBR), the output of most learned drone
    /// controllers: a body-rate loop runs at the control rate and tracks the command the
    /// host sets in the references ([`crate::control::Reference::rate_command`],
    /// [`crate::control::rate_control`]), with the cascaded gains' `kd_att` as its rate
    /// gains. Quadrotor only.
    Rate,
}

impl ControllerKind {
    /// Name as used in config files and JSON output.
    pub fn name(self) -> &'static str {
        match self {
            ControllerKind::Cascaded => "cascaded",
            ControllerKind::Lqr => "lqr",
            ControllerKind::Direct => "direct",
            ControllerKind::Rate => "rate",
        }
    }
}

/// Which feed-forward terms of the reference the controllers use.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum FeedForward {
    /// Feedback on position and velocity only: the reference's acceleration, jerk, snap
    /// and yaw derivatives are ignored.
    Off,
    /// Acceleration feed-forward only (thrust and tilt), no body-rate terms.
    Acceleration,
    /// Acceleration plus the flatness feed-forward of body rates (from jerk and yaw rate)
    /// and angular acceleration (from snap and yaw acceleration).
    #[default]
    Full,
}

impl FeedForward {
    /// Name as used in config files.
    pub fn name(self) -> &'static str {
        match self {
            FeedForward::Off => "off",
            FeedForward::Acceleration => "acceleration",
            FeedForward::Full => "full",
        }
    }
}

/// Settings shared by the whole batch.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SimConfig {
    /// Physics time step (s).
    pub dt: f32,
    /// Integrator of the rigid-body dynamics.
    pub integrator: Integrator,
    /// Controller kind.
    pub controller: ControllerKind,
    /// The controller runs every `ctrl_decimation` physics steps (zero-order hold in
    /// between); 1 = every step.
    pub ctrl_decimation: u32,
    /// A drone counts as settled once its position error stays below this (m).
    pub settle_band: f32,
    /// Ground plane height (m, world z): a drone below it is flagged crashed. `None`
    /// disables the check.
    pub ground_z: Option<f32>,
    /// A drone farther than this from the world origin is flagged diverged (m).
    pub max_position: f32,
    /// A drone spinning faster than this about any body axis is flagged diverged (rad/s).
    pub max_rate: f32,
    /// Random gusts and impulses (off by default).
    pub disturbance: RandomDisturbance,
    /// Feed-forward terms taken from the reference (setpoint or trajectory).
    pub feedforward: FeedForward,
}

/// Random disturbances, drawn inside the step from the counter-based generator of
/// [`crate::rng`] keyed by `(seed, drone id, step, stream)`, so a seed reproduces a run
/// exactly on the CPU (any thread count) and within rounding on the GPU.
///
/// - Gust: a world-frame force following an Ornstein–Uhlenbeck process per axis,
///   `dF = −F/τ dt + σ √(2/τ) dW`, discretized exactly (`F ← a F + σ √(1−a²) n`,
///   `a = e^{−dt/τ}`), started from its stationary distribution.
/// - Impulses: in each step, with probability `impulse_rate · dt`, a force impulse
///   (world frame, N·s) and a torque impulse (body frame, N·m·s), each component normal
///   with the given standard deviation, delivered as a constant force/torque over that
///   one step.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RandomDisturbance {
    /// Seed of the disturbance streams.
    pub seed: u64,
    /// Stationary standard deviation of the gust force per world axis (N); 0 = no gust.
    pub gust_std: [f32; 3],
    /// Correlation time of the gust process (s).
    pub gust_tau: f32,
    /// Mean number of random impulses per second (1/s); 0 = none.
    pub impulse_rate: f32,
    /// Standard deviation of each force-impulse component, world frame (N·s).
    pub impulse_force_std: f32,
    /// Standard deviation of each torque-impulse component, body frame (N·m·s).
    pub impulse_torque_std: f32,
}

impl RandomDisturbance {
    /// True if gusts are on.
    pub fn has_gust(&self) -> bool {
        self.gust_std.iter().any(|&s| s > 0.0)
    }

    /// True if impulses are on.
    pub fn has_impulses(&self) -> bool {
        self.impulse_rate > 0.0 && (self.impulse_force_std > 0.0 || self.impulse_torque_std > 0.0)
    }

    /// Checks every field (`field` prefixes the names, e.g. `config.disturbance`).
    pub fn validate(&self, field: &str) -> Result<()> {
        for (k, &s) in self.gust_std.iter().enumerate() {
            check_non_negative(format_args!("{field}.gust_std[{k}]"), s)?;
        }
        if self.has_gust() {
            check_positive(format_args!("{field}.gust_tau"), self.gust_tau)?;
        } else {
            check_non_negative(format_args!("{field}.gust_tau"), self.gust_tau)?;
        }
        check_non_negative(format_args!("{field}.impulse_rate"), self.impulse_rate)?;
        check_non_negative(format_args!("{field}.impulse_force_std"), self.impulse_force_std)?;
        check_non_negative(format_args!("{field}.impulse_torque_std"), self.impulse_torque_std)?;
        Ok(())
    }
}

impl Default for SimConfig {
    fn default() -> Self {
        SimConfig {
            dt: 0.002,
            integrator: Integrator::Rk4,
            controller: ControllerKind::Cascaded,
            ctrl_decimation: 1,
            settle_band: 0.05,
            ground_z: None,
            max_position: 1.0e3,
            max_rate: 200.0,
            disturbance: RandomDisturbance::default(),
            feedforward: FeedForward::Full,
        }
    }
}

impl SimConfig {
    /// Checks every field.
    pub fn validate(&self) -> Result<()> {
        check_positive("config.dt", self.dt)?;
        if self.dt > 0.1 {
            return Err(Error::invalid("config.dt", self.dt, "at most 0.1 s"));
        }
        if self.ctrl_decimation == 0 {
            return Err(Error::invalid("config.ctrl_decimation", 0, "an integer >= 1"));
        }
        check_positive("config.settle_band", self.settle_band)?;
        if let Some(z) = self.ground_z {
            if !z.is_finite() {
                return Err(Error::invalid("config.ground_z", z, "a finite height (m) or none"));
            }
        }
        check_positive("config.max_position", self.max_position)?;
        check_positive("config.max_rate", self.max_rate)?;
        self.disturbance.validate("config.disturbance")?;
        if self.disturbance.impulse_rate * self.dt > 1.0 {
            return Err(Error::invalid(
                "config.disturbance.impulse_rate",
                self.disturbance.impulse_rate,
                format!("at most 1/dt = {} per second", 1.0 / self.dt),
            ));
        }
        Ok(())
    }

    /// True if the controller runs on global step `step`.
    pub fn is_control_step(&self, step: u64) -> bool {
        self.controller != ControllerKind::Direct && step.is_multiple_of(self.ctrl_decimation as u64)
    }

    /// Control period (s): `dt · ctrl_decimation`.
    pub fn dt_ctrl(&self) -> f32 {
        self.dt * self.ctrl_decimation as f32
    }
}
