//! The planar drone as a [`Vehicle`]: its per-drone constants ([`PlanarConstants`]:
//! models, gains, references), how the builder lays them out, and the types a user hands
//! it ([`PlanarInitialState`]). Its CPU step loop hooks are in `cpu.rs`, its WGSL program
//! in `gpu.rs`; [`PlanarSim`] and [`PlanarSimBuilder`] are the generic engine's types for
//! it, and their docs say how [`SimConfig`] fields and trajectories read for the planar
//! drone.

use super::{PlanarDisturbance, PlanarGains, PlanarModel, PlanarParams, PlanarPreset, PlanarReference, PlanarState};
use crate::batch::{gust_start, impl_validate, Batch, BatchVehicle, ControllerKind, PerDrone, SimConfig};
use crate::error::{check_finite, Error, Result};
use crate::math::Real;
use crate::memory::Footprint;
use crate::sim::Vehicle;
use crate::trajectory::TrajSample;
use serde::{Deserialize, Serialize};

/// Host bytes per drone of a planar batch ([`Footprint`]; constants per drone if
/// `per_drone`): the builder's parameters, disturbances, gains, setpoints and initial
/// states, and the batch's models, gains and references laid out from them. An initial
/// state is counted at the size of a full state, which bounds it.
pub fn footprint(per_drone: bool) -> Footprint {
    use std::mem::size_of;
    let constants = size_of::<PlanarParams>()
        + size_of::<PlanarDisturbance>()
        + size_of::<PlanarModel>()
        + 2 * size_of::<PlanarGains>()
        + 2 * size_of::<PlanarReference>()
        + size_of::<PlanarState<f32>>();
    Footprint::new(size_of::<PlanarState<f32>>(), constants, per_drone)
}

/// Initial state of one planar drone. Both rotors start commanded to, and producing, the
/// hover thrust `m g / 2` (clamped to the rotor's limits).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PlanarInitialState {
    /// Position `[x, y]`, world frame, y up (m).
    pub position: [f32; 2],
    /// Velocity `[vx, vy]` (m/s).
    pub velocity: [f32; 2],
    /// Attitude θ (rad), wrapped into `(−π, π]` when the batch is built.
    pub theta: f32,
    /// Angular velocity θ̇ (rad/s).
    pub omega: f32,
}

impl PlanarInitialState {
    /// At rest, level, at `position` (m; an array or e.g. a `glam::Vec2`).
    pub fn at(position: impl Into<[f32; 2]>) -> Self {
        PlanarInitialState { position: position.into(), ..Default::default() }
    }

    /// Checks that every component is finite; `field` prefixes the names.
    pub fn validate(&self, field: &str) -> Result<()> {
        for k in 0..2 {
            check_finite(format!("{field}.position[{k}]"), self.position[k])?;
            check_finite(format!("{field}.velocity[{k}]"), self.velocity[k])?;
        }
        check_finite(format!("{field}.theta"), self.theta)?;
        check_finite(format!("{field}.omega"), self.omega)
    }
}

/// The planar reference of a trajectory sample: its x and y axes as `(px, py)`, position
/// through snap (z and yaw are dropped). What the batch tracks on a trajectory.
#[inline(always)]
pub fn planar_trajectory_reference<R: Real>(s: &TrajSample<R>) -> PlanarReference<R> {
    let xy = |v: [R; 3]| [v[0], v[1]];
    PlanarReference { pos: xy(s.pos), vel: xy(s.vel), acc: xy(s.acc), jerk: xy(s.jerk), snap: xy(s.snap) }
}

/// The planar drone (2 rotors, in the vertical plane).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Planar;

/// A batch of planar drones and the backend (CPU or GPU) that advances it.
///
/// Both backends run the same step (`planar_step` and its WGSL twin in
/// `shaders/planar_step.wgsl`) in the same order; the CPU is the reference and the GPU
/// agrees within the named tolerances of `tests/gpu/planar.rs`.
///
/// # How the [`SimConfig`] fields read for the planar drone
///
/// - `dt`, `integrator`, `ctrl_decimation`, `settle_band`, `max_position`, `feedforward`:
///   as for the quadrotor (`feedforward = acceleration` keeps `a_r` and drops jerk and
///   snap, `off` drops all three).
/// - `controller`: [`ControllerKind::Cascaded`](crate::batch::ControllerKind) (the flatness-based controller of
///   [`planar_control`](super::planar_control)), [`ControllerKind::Rate`](crate::batch::ControllerKind) (the pitch-rate
///   loop of [`planar_rate_control`](super::planar_rate_control), commands packed by
///   [`PlanarReference::rate_command`](super::PlanarReference::rate_command)) or [`ControllerKind::Direct`](crate::batch::ControllerKind) (rotor
///   thrusts set with [`Sim::set_rotor_thrusts`](crate::sim::Sim::set_rotor_thrusts)). [`ControllerKind::Lqr`](crate::batch::ControllerKind) is
///   rejected (`config.controller`): the planar batch has no LQR controller yet.
/// - `ground_z`: the ground height along world **y**, the planar drone's vertical axis.
/// - `max_rate`: the bound on `|ω|`.
/// - `disturbance`: random gusts and impulses, as for the quadrotor restricted to the
///   plane, with the same generator, key (`drone_key(seed, id_offset + i)`,
///   [`SimBuilder::drone_id_offset`](crate::sim::SimBuilder::drone_id_offset)) and streams ([`crate::step::streams`]), so a
///   planar drone draws the very numbers a quadrotor with the same id draws on those
///   streams. The gust is a world-frame force in x and y, an Ornstein–Uhlenbeck process
///   kept in the state ([`PlanarState::gust`]) and started from its stationary
///   distribution: **`gust_std[0]` is its σ along x and `gust_std[1]` along y;
///   `gust_std[2]` is not used** (the plane has no z). An impulse adds a world force
///   (`impulse_force_std`, x and y components of the force streams) and a torque about
///   the plane normal (`impulse_torque_std`, the first torque-stream component), each
///   held over one step. Constant forces and torques are set per drone with
///   [`SimBuilder::disturbances`](crate::sim::SimBuilder::disturbances); the random ones add to them.
///
/// # Trajectories
///
/// A [`Trajectory`](crate::trajectory::Trajectory) is three-dimensional; the planar drone flies its **x and y axes** as
/// `(px, py)` and ignores z and yaw. The trajectory's x–y plane is the planar drone's
/// vertical plane (world y up): a figure-8 centred at `(0, 1, 0)`, e.g.
/// `Trajectory::figure8([0.0, 1.0, 0.0], 1.0, 0.5, 5.0, 1)`, is flown 1 m above the
/// origin. As for the quadrotor, trajectory time is simulation time, the full reference
/// (position … snap) is sampled on control steps and held in between, the metrics compare
/// the position at the end of each step with the trajectory's position at that time, and
/// the trajectory is held at its end. With a trajectory the setpoints are not used.
pub type PlanarSim = crate::sim::Sim<Planar>;
/// Collects and validates what a batch of planar drones needs (see [`PlanarSim`]).
pub type PlanarSimBuilder = crate::sim::SimBuilder<Planar>;

/// The per-drone constants of a planar batch, 1 (shared) or N values each.
#[derive(Clone, Debug, PartialEq)]
pub struct PlanarConstants {
    /// Step constants derived from the parameters and disturbances.
    pub models: Vec<PlanarModel>,
    /// Controller gains.
    pub gains: Vec<PlanarGains>,
    /// References (setpoints, with their feed-forward).
    pub refs: Vec<PlanarReference>,
}

impl_validate!(PlanarGains, PlanarReference, PlanarInitialState, PlanarDisturbance);

impl BatchVehicle for Planar {
    type State = PlanarState;
    type Constants = PlanarConstants;
    const NAME: &'static str = "planar drone";
    const ROTORS: usize = 2;
    const DIMS: usize = 2;
    const STATE_COMPONENTS: usize = super::PLANAR_STATE_FLOATS;
    const CONSTANT_ARRAYS: usize = 3;
    // pos 2, vel 2, theta 1, omega 1, thrust 2, then thrust_cmd.
    const ROTOR_COMMAND_COMPONENTS: std::ops::Range<usize> = 8..10;
    const REFERENCE_ARRAY: usize = 2;

    fn position(state: &PlanarState, axis: usize) -> &[f32] {
        &state.pos[axis]
    }
    fn mass(c: &PlanarConstants, i: usize) -> f32 {
        c.models[i % c.models.len()].mass
    }
    fn setpoint_position(c: &PlanarConstants, i: usize) -> [f32; 3] {
        let [x, y] = c.refs[i % c.refs.len()].pos;
        [x, y, 0.0]
    }
    fn constants_bytes(c: &PlanarConstants) -> usize {
        std::mem::size_of_val(c.models.as_slice())
            + std::mem::size_of_val(c.gains.as_slice())
            + std::mem::size_of_val(c.refs.as_slice())
    }
    /// The planar step has the cascaded, the rate and the direct controller (the builder
    /// already refuses LQR; this keeps a hand-made batch from reaching a backend).
    fn unsupported(config: &SimConfig, _: &PlanarConstants) -> Option<String> {
        matches!(config.controller, ControllerKind::Lqr)
            .then(|| format!("the planar drone has no {} controller", config.controller.name()))
    }
}

impl Vehicle for Planar {
    type Params = PlanarParams;
    type Gains = PlanarGains;
    type Setpoint = PlanarReference;
    type Initial = PlanarInitialState;
    type Disturbance = PlanarDisturbance;
    type Model = PlanarModel;
    type Extra = ();
    const NOTE: &'static str = ", planar drone";
    fn footprint(_builder: &crate::sim::SimBuilder<Self>, per_drone: bool) -> Footprint {
        footprint(per_drone)
    }

    fn default_params() -> PlanarParams {
        PlanarPreset::Crazyflie.params()
    }
    fn default_gains() -> PlanarGains {
        PlanarPreset::Crazyflie.gains()
    }
    fn default_setpoint() -> PlanarReference {
        PlanarReference::at([0.0, 1.0])
    }
    fn default_initial() -> PlanarInitialState {
        PlanarInitialState::at([0.0, 1.0])
    }
    fn check_config(config: &SimConfig) -> Result<()> {
        if matches!(config.controller, ControllerKind::Lqr) {
            return Err(Error::invalid(
                "config.controller",
                config.controller.name(),
                "cascaded, rate or direct (the planar batch has no LQR controller)",
            ));
        }
        Ok(())
    }
    fn model(p: &PlanarParams, d: &PlanarDisturbance, dt: f32, field: &str) -> Result<PlanarModel> {
        PlanarModel::new(p, d, dt, field)
    }

    fn constants(b: &PlanarSimBuilder, models: Vec<PlanarModel>, gains: Vec<PlanarGains>) -> Result<PlanarConstants> {
        let refs = references(&b.setpoints)?;
        Ok(PlanarConstants { models, gains, refs })
    }

    fn replace_setpoints(c: &mut PlanarConstants, setpoints: &PerDrone<PlanarReference>) -> Result<()> {
        c.refs = references(setpoints)?;
        Ok(())
    }

    fn initial_state(b: &PlanarSimBuilder, c: &PlanarConstants) -> PlanarState {
        let n = b.drones;
        let mut state = PlanarState::zeros(n);
        for i in 0..n {
            let init = b.initial.get(i).copied().unwrap_or_default();
            let m = &c.models[i % c.models.len()];
            Self::write_start(&init, m, &b.config, b.id_offset.wrapping_add(i as u32), &mut state, i);
        }
        state
    }

    const MODEL_ARRAY: usize = 0;
    fn models(c: &PlanarConstants) -> &[PlanarModel] {
        &c.models
    }
    fn models_mut(c: &mut PlanarConstants) -> &mut Vec<PlanarModel> {
        &mut c.models
    }
    fn write_start(
        init: &PlanarInitialState,
        m: &PlanarModel,
        config: &SimConfig,
        id: u32,
        state: &mut PlanarState,
        i: usize,
    ) {
        let hover = ((m.mass as f64 * crate::model::GRAVITY / 2.0) as f32).clamp(m.thrust_min, m.thrust_max);
        use std::f64::consts::{PI, TAU};
        let t = init.theta as f64;
        // Wrapped into (−π, π].
        let theta = (t - TAU * ((t - PI) / TAU).ceil()) as f32;
        // The quadrotor's stationary gust start (same key and stream), x and y.
        let [gx, gy, _] = gust_start(config, id);
        let s = PlanarState {
            pos: init.position,
            vel: init.velocity,
            theta: [theta],
            omega: [init.omega],
            thrust: [hover; 2],
            thrust_cmd: [hover; 2],
            pos_int: [0.0; 2],
            gust: [gx, gy],
        };
        state.set_drone(i, &s);
    }

    fn write_rotor_commands(c: &PlanarConstants, state: &mut PlanarState, thrusts: &[f32]) {
        for i in 0..state.len() {
            let m = &c.models[i % c.models.len()];
            for r in 0..2 {
                state.thrust_cmd[r][i] = thrusts[2 * i + r].clamp(m.thrust_min, m.thrust_max);
            }
        }
    }
}

/// The validated references of `setpoints`.
fn references(setpoints: &PerDrone<PlanarReference>) -> Result<Vec<PlanarReference>> {
    Ok(setpoints.try_map("setpoints", |s, f| s.validate(f).map(|_| *s))?.into_values())
}

impl PlanarSimBuilder {
    /// Uses a preset's parameters and default gains for every drone.
    pub fn preset(mut self, preset: PlanarPreset) -> Self {
        self.params = preset.params().into();
        self.gains = preset.gains().into();
        self
    }
}

impl PlanarSim {
    /// Per-drone step constants (1 or N).
    pub fn models(&self) -> &[PlanarModel] {
        &self.batch().constants.models
    }

    /// Where drone `i` should be now (m, `[x, y]`): its trajectory's x–y position at the
    /// current time, or its setpoint's position.
    pub fn target_position(&self, i: usize) -> [f32; 2] {
        let [x, y, _] = self.target(i);
        [x, y]
    }
}

impl Batch<Planar> {
    /// Per-drone step constants (1 or N).
    pub fn models(&self) -> &[PlanarModel] {
        &self.constants.models
    }
    /// Per-drone gains (1 or N).
    pub fn gains(&self) -> &[PlanarGains] {
        &self.constants.gains
    }
    /// Per-drone references (1 or N).
    pub fn references(&self) -> &[PlanarReference] {
        &self.constants.refs
    }
}
