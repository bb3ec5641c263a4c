//! The quadrotor as a [`Vehicle`]: its per-drone constants ([`QuadConstants`]: models,
//! cascaded gains, LQR gains, references), how the builder lays them out, its CPU step
//! loop hooks (`cpu.rs`) and its WGSL program (`gpu.rs`). The physics and control it
//! runs are the lower layers' ([`crate::model`], [`crate::control`], [`crate::step`]).
//!
//! [`Sim`] and [`SimBuilder`] are the generic engine's types for it, with the
//! quadrotor-only builder methods ([`SimBuilder::preset`], [`SimBuilder::lqr_gains`]).

mod cpu;
mod edit;
#[cfg(feature = "gpu")]
mod gpu;

pub use cpu::{QuadGroup, QuadLanes};

use crate::batch::{
    gust_start, impl_validate, Batch, BatchVehicle, ControllerKind, InitialState, PerDrone, QuadState, SimConfig,
    STATE_BYTES_PER_DRONE,
};
use crate::control::lqr::LqrGain;
use crate::control::{Gains, Reference, Setpoint};
use crate::error::Result;
use crate::memory::Footprint;
use crate::model::presets::Preset;
use crate::model::{speed_from_thrust, Disturbance, DroneModel, QuadParams};
use crate::sim::Vehicle;

/// Host bytes per drone of a quadrotor batch ([`Footprint`]): `per_drone` when the
/// constants are given per drone (the worst case, and what sweeps and scenarios with a
/// start spread do), `lqr` when it carries one LQR gain per drone. The constants are
/// what the builder holds (parameters, disturbances, gains, setpoints, initial states,
/// LQR gains) and what the batch lays out from them (models, gains, references, LQR
/// gains): both are alive while a batch is built.
pub fn footprint(per_drone: bool, lqr: bool) -> Footprint {
    use std::mem::size_of;
    let constants = size_of::<QuadParams>()
        + size_of::<Disturbance>()
        + size_of::<DroneModel>()
        + 2 * size_of::<Gains>()
        + size_of::<Setpoint>()
        + size_of::<Reference>()
        + size_of::<InitialState>()
        + if lqr { 2 * size_of::<LqrGain>() } else { 0 };
    Footprint::new(size_of::<QuadState<f32>>(), constants, per_drone)
}

/// The quadrotor (4 rotors, 3-D rigid body, quaternion attitude).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Quadrotor;

/// A batch of quadrotors and the backend that advances it.
pub type Sim = crate::sim::Sim<Quadrotor>;
/// Collects and validates what a batch of quadrotors needs.
pub type SimBuilder = crate::sim::SimBuilder<Quadrotor>;

/// The per-drone constants of a quadrotor batch, 1 (shared) or N values each.
#[derive(Clone, Debug, PartialEq)]
pub struct QuadConstants {
    /// Step constants derived from the parameters and disturbances.
    pub models: Vec<DroneModel>,
    /// Cascaded-controller gains.
    pub gains: Vec<Gains>,
    /// LQR gains (empty unless the controller is LQR).
    pub lqr: Vec<LqrGain>,
    /// References (the setpoints with their half-yaw sine and cosine).
    pub refs: Vec<Reference>,
}

/// Index of the references among [`QuadConstants`]' arrays (models, gains, references,
/// LQR gains: the GPU's binding order).
const REFERENCES: usize = 2;

impl_validate!(Gains, Setpoint, InitialState, Disturbance, LqrGain);

impl BatchVehicle for Quadrotor {
    type State = QuadState;
    type Constants = QuadConstants;
    const NAME: &'static str = "quadrotor";
    const ROTORS: usize = 4;
    const DIMS: usize = 3;
    const STATE_COMPONENTS: usize = 27;
    const CONSTANT_ARRAYS: usize = 4;
    // pos 3, vel 3, quat 4, omega 3, rotor_speed 4, then rotor_cmd.
    const ROTOR_COMMAND_COMPONENTS: std::ops::Range<usize> = 17..21;
    const REFERENCE_ARRAY: usize = REFERENCES;

    fn position(state: &QuadState, axis: usize) -> &[f32] {
        &state.pos[axis]
    }
    fn mass(c: &QuadConstants, i: usize) -> f32 {
        c.models[i % c.models.len()].mass
    }
    fn setpoint_position(c: &QuadConstants, i: usize) -> [f32; 3] {
        c.refs[i % c.refs.len()].pos
    }
    fn constants_bytes(c: &QuadConstants) -> usize {
        std::mem::size_of_val(c.models.as_slice())
            + std::mem::size_of_val(c.gains.as_slice())
            + std::mem::size_of_val(c.lqr.as_slice())
            + std::mem::size_of_val(c.refs.as_slice())
    }
    /// The shader would read the zeroed dummy instead of LQR gains.
    fn unsupported(config: &SimConfig, c: &QuadConstants) -> Option<String> {
        (config.controller == ControllerKind::Lqr && c.lqr.is_empty())
            .then(|| "the LQR controller needs LQR gains, the batch has none".to_string())
    }
}
const _: () = assert!(STATE_BYTES_PER_DRONE == 4 * (27 + crate::batch::METRIC_FLOATS + 1));

impl Vehicle for Quadrotor {
    type Params = QuadParams;
    type Gains = Gains;
    type Setpoint = Setpoint;
    type Initial = InitialState;
    type Disturbance = Disturbance;
    type Model = DroneModel;
    /// LQR gains, if given ([`SimBuilder::lqr_gains`]).
    type Extra = Option<PerDrone<LqrGain>>;
    const NOTE: &'static str = "";
    fn footprint(builder: &crate::sim::SimBuilder<Self>, per_drone: bool) -> Footprint {
        footprint(per_drone, builder.extra.is_some() || builder.config.controller == ControllerKind::Lqr)
    }

    fn default_params() -> QuadParams {
        Preset::Crazyflie.params()
    }
    fn default_gains() -> Gains {
        Preset::Crazyflie.gains()
    }
    fn default_setpoint() -> Setpoint {
        Setpoint::at([0.0, 0.0, 1.0], 0.0)
    }
    fn default_initial() -> InitialState {
        InitialState::at([0.0, 0.0, 1.0])
    }
    fn check_config(_: &SimConfig) -> Result<()> {
        Ok(())
    }
    fn model(p: &QuadParams, d: &Disturbance, dt: f32, field: &str) -> Result<DroneModel> {
        DroneModel::new(p, d, dt, field)
    }

    /// Without LQR gains, an LQR batch gets [`LqrGain::default_for`] each parameter set.
    fn constants(b: &SimBuilder, models: Vec<DroneModel>, gains: Vec<Gains>) -> Result<QuadConstants> {
        let lqr = match (&b.extra, b.config.controller) {
            (Some(l), _) => {
                l.check_len("lqr_gains", b.drones)?;
                l.try_map("lqr_gains", |g, f| g.validate(f).map(|_| *g))?.into_values()
            }
            (None, ControllerKind::Lqr) => b.params.try_map("params", |p, _| LqrGain::default_for(p))?.into_values(),
            (None, _) => Vec::new(),
        };
        let refs = references(&b.setpoints)?;
        Ok(QuadConstants { models, gains, lqr, refs })
    }

    fn replace_setpoints(c: &mut QuadConstants, setpoints: &PerDrone<Setpoint>) -> Result<()> {
        c.refs = references(setpoints)?;
        Ok(())
    }

    fn initial_state(b: &SimBuilder, c: &QuadConstants) -> QuadState {
        let n = b.drones;
        let mut state = QuadState::zeros(n);
        for i in 0..n {
            let init = b.initial.get(i).copied().unwrap_or_default();
            let m = &c.models[i % c.models.len()];
            state.set_drone(i, &hover_state(&init, m, &b.config, b.id_offset.wrapping_add(i as u32)));
        }
        state
    }

    const MODEL_ARRAY: usize = 0;
    fn models(c: &QuadConstants) -> &[DroneModel] {
        &c.models
    }
    fn models_mut(c: &mut QuadConstants) -> &mut Vec<DroneModel> {
        &mut c.models
    }
    fn write_start(init: &InitialState, m: &DroneModel, config: &SimConfig, id: u32, state: &mut QuadState, i: usize) {
        state.set_drone(i, &hover_state(init, m, config, id));
    }

    fn write_rotor_commands(c: &QuadConstants, state: &mut QuadState, thrusts: &[f32]) {
        for i in 0..state.pos[0].len() {
            let m = &c.models[i % c.models.len()];
            for r in 0..4 {
                let t = thrusts[4 * i + r].clamp(m.thrust_min, m.thrust_max);
                state.rotor_cmd[r][i] = speed_from_thrust(m.inv_k_f, t);
            }
        }
    }
}

/// The state of a drone starting from `init` (attitude normalized) with its rotors at
/// hover (clamped to their limits), a zero error integral and the gust process's
/// stationary draw for random-stream id `id`.
fn hover_state(init: &InitialState, m: &DroneModel, config: &SimConfig, id: u32) -> QuadState<f32> {
    let qn = init.attitude.iter().map(|x| x * x).sum::<f32>().sqrt();
    let hover =
        speed_from_thrust(m.inv_k_f, (m.mass * crate::model::GRAVITY as f32 / 4.0).clamp(m.thrust_min, m.thrust_max));
    QuadState {
        pos: init.position,
        vel: init.velocity,
        quat: init.attitude.map(|x| x / qn),
        omega: init.omega,
        rotor_speed: [hover; 4],
        rotor_cmd: [hover; 4],
        pos_int: [0.0; 3],
        gust: gust_start(config, id),
    }
}

/// The validated references of `setpoints` (the half-yaw sine and cosine precomputed).
fn references(setpoints: &PerDrone<Setpoint>) -> Result<Vec<Reference>> {
    Ok(setpoints.try_map("setpoints", |s, f| s.validate(f).map(|_| s.reference()))?.into_values())
}

impl SimBuilder {
    /// Uses a preset's parameters and default gains for every drone.
    pub fn preset(mut self, preset: Preset) -> Self {
        self.params = preset.params().into();
        self.gains = preset.gains().into();
        self
    }

    /// LQR gains (shared or per drone), used with [`ControllerKind::Lqr`]. Without them,
    /// each parameter set gets [`LqrGain::default_for`].
    pub fn lqr_gains(mut self, gains: impl Into<PerDrone<LqrGain>>) -> Self {
        self.extra = Some(gains.into());
        self
    }
}

impl Sim {
    /// Where drone `i` should be now (m): its trajectory's position at the current time,
    /// or its setpoint's position.
    pub fn target_position(&self, i: usize) -> [f32; 3] {
        self.target(i)
    }
}

impl Batch<Quadrotor> {
    /// Per-drone step constants (1 or N), `DroneModel` layout.
    pub fn models(&self) -> &[DroneModel] {
        &self.constants.models
    }
    /// Per-drone gains (1 or N).
    pub fn gains(&self) -> &[Gains] {
        &self.constants.gains
    }
    /// Per-drone LQR gains (1 or N; empty unless the controller is LQR).
    pub fn lqr_gains(&self) -> &[LqrGain] {
        &self.constants.lqr
    }
    /// Per-drone references (1 or N).
    pub fn references(&self) -> &[Reference] {
        &self.constants.refs
    }
}
