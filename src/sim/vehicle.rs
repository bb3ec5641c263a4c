//! [`Vehicle`]: everything [`Sim`](super::Sim) and [`SimBuilder`](super::SimBuilder)
//! need from a vehicle, on top of what the backends need ([`CpuVehicle`], and
//! `GpuVehicle` with the `gpu` feature): the types a user hands the builder, how they
//! are validated and turned into per-drone constants and an initial state, and how a
//! policy's rotor commands are written.
//!
//! A new vehicle (e.g. a hexarotor from another mixer) lives in its own module and
//! implements, in that module: `BatchVehicle` (state and constant types, position
//! components, rotor count, mass, setpoint position), `CpuVehicle` (gather a 16-drone
//! group, trajectory reference, one step on `Lanes`), `GpuVehicle` (its WGSL program,
//! constant-array bindings and bytes, controller codes, state component map) and
//! [`Vehicle`]; and the WGSL twin of its step (`shaders/`). Nothing else changes.

use super::SimBuilder;
use crate::batch::{PerDrone, SimConfig, Validate};
use crate::cpu::CpuVehicle;
use crate::error::Result;

/// The backends a vehicle runs on: the CPU's, and with the `gpu` feature the GPU's.
#[cfg(feature = "gpu")]
pub trait Backends: CpuVehicle + crate::gpu::GpuVehicle {}
#[cfg(feature = "gpu")]
impl<V: CpuVehicle + crate::gpu::GpuVehicle> Backends for V {}

/// The backends a vehicle runs on: the CPU's (built without the `gpu` feature).
#[cfg(not(feature = "gpu"))]
pub trait Backends: CpuVehicle {}
#[cfg(not(feature = "gpu"))]
impl<V: CpuVehicle> Backends for V {}

/// A vehicle a [`Sim`](super::Sim) can fly: what the builder takes, validates and lays
/// out.
pub trait Vehicle: Backends {
    /// Physical parameters (what a user sets), shared or per drone.
    type Params: Copy + std::fmt::Debug + Send + Sync;
    /// Controller gains.
    type Gains: Copy + std::fmt::Debug + Validate + Send + Sync;
    /// A setpoint (what the drone holds without a trajectory).
    type Setpoint: Copy + std::fmt::Debug + Validate + Send + Sync;
    /// An initial state.
    type Initial: Copy + std::fmt::Debug + Default + Validate + Send + Sync;
    /// A constant external disturbance.
    type Disturbance: Copy + std::fmt::Debug + Default + Validate + Send + Sync;
    /// What the step reads of the parameters (derived once per batch).
    type Model: Copy + std::fmt::Debug + Send + Sync;
    /// Builder inputs only this vehicle has (e.g. the quadrotor's LQR gains).
    type Extra: Clone + std::fmt::Debug + Default + Send + Sync;
    /// Appended to the backend note (e.g. `", planar drone"`; empty for the quadrotor).
    const NOTE: &'static str;

    /// The builder's default parameters.
    fn default_params() -> Self::Params;
    /// The builder's default gains.
    fn default_gains() -> Self::Gains;
    /// The builder's default setpoint.
    fn default_setpoint() -> Self::Setpoint;
    /// The builder's default initial state.
    fn default_initial() -> Self::Initial;
    /// Refuses settings the vehicle cannot fly (errors name the field).
    fn check_config(config: &SimConfig) -> Result<()>;
    /// Validates `params` (errors prefixed with `field`) and derives the step's model.
    fn model(params: &Self::Params, disturbance: &Self::Disturbance, dt: f32, field: &str) -> Result<Self::Model>;
    /// The per-drone constants of a batch: the validated `models` (1 per distinct
    /// parameter and disturbance) and `gains`, the setpoints (validated here) and the
    /// vehicle's extra inputs of `builder`.
    fn constants(
        builder: &SimBuilder<Self>,
        models: Vec<Self::Model>,
        gains: Vec<Self::Gains>,
    ) -> Result<Self::Constants>;
    /// Validates `setpoints` (their length is checked) and replaces the constants'
    /// references with them.
    fn replace_setpoints(constants: &mut Self::Constants, setpoints: &PerDrone<Self::Setpoint>) -> Result<()>;
    /// The initial state of every drone (rotors at hover), the gusts started from their
    /// stationary distribution ([`gust_start`](crate::batch::gust_start)).
    fn initial_state(builder: &SimBuilder<Self>, constants: &Self::Constants) -> Self::State;
    /// Host bytes per drone of a batch ([`crate::memory::Footprint`]), `per_drone` when
    /// its constants are given per drone; the builder checks it against free memory.
    fn footprint(builder: &SimBuilder<Self>, per_drone: bool) -> crate::memory::Footprint;
    /// Writes rotor thrust commands (N, `thrusts[ROTORS * drone + rotor]`, finite)
    /// into the state's rotor-command components, clamped to each rotor's limits.
    fn write_rotor_commands(constants: &Self::Constants, state: &mut Self::State, thrusts: &[f32]);
    /// Index of the models among the constant arrays (what
    /// [`Sim::set_drone_params`](super::Sim::set_drone_params) marks as changed).
    const MODEL_ARRAY: usize;
    /// The per-drone models of a batch's constants (1 shared or one per drone).
    fn models(constants: &Self::Constants) -> &[Self::Model];
    /// [`Vehicle::models`], to replace one.
    fn models_mut(constants: &mut Self::Constants) -> &mut Vec<Self::Model>;
    /// Writes drone `i`'s start from `initial` into `state`: rotors at hover (clamped to
    /// their limits) under `model`, error integral zero, the gust process's stationary
    /// draw for random-stream id `id` under `config`.
    fn write_start(
        initial: &Self::Initial,
        model: &Self::Model,
        config: &SimConfig,
        id: u32,
        state: &mut Self::State,
        i: usize,
    );
}
