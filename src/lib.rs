//! # quadbatch
//!
//! Batched simulation of many independent quadrotors in lockstep, each with its own
//! parameters, gains, setpoint and initial state, on the CPU (rayon, SIMD lanes) or on a
//! GPU (WGSL compute shaders through wgpu).
//!
//! The model — frames and units, rotor and rigid-body equations, controllers, flatness
//! maps, trajectories, the step order and the determinism rules, with their published
//! sources — is written out in `docs/model.md`, which ships with the crate.
//!
//! ```
//! use quadbatch::{Sim, Setpoint, InitialState, PerDrone};
//! // 1000 Crazyflies, each starting 1 m below its setpoint.
//! let mut sim = Sim::builder(1000)
//!     .initial(InitialState::at([0.0, 0.0, 0.0]))
//!     .setpoints(Setpoint::at([0.0, 0.0, 1.0], 0.0))
//!     .build()?;
//! sim.step(2500)?; // 5 s at dt = 2 ms
//! assert!((sim.state().pos[2][0] - 1.0).abs() < 0.02);
//! # Ok::<(), quadbatch::Error>(())
//! ```
//!
//! Layers, each importing only those before it: [`math`] (scalar-generic vectors) →
//! [`model`] (rotors, mixer, dynamics, presets) → [`control`] (cascaded and LQR
//! controllers, flatness) → [`batch`] (per-drone parameters, SoA state, metrics, status,
//! the vehicle-independent [`batch::Batch`] and reduction) and [`step`] (one step, both
//! backends' order) → [`cpu`] (the rayon backend) and `gpu` (the WGSL backend) → [`sim`]
//! (the generic [`sim::Sim`] and [`sim::SimBuilder`] over a [`Vehicle`]) → the vehicles
//! ([`quadrotor`]: [`Sim`]; [`planar`]: [`PlanarSim`]) → [`scenario`] (TOML scenarios),
//! [`sweep`] (Monte-Carlo gain sweeps) and the `quadbatch` binary.

#![warn(missing_docs)]

pub mod batch;
pub mod config_file;
pub mod control;
pub mod cpu;
pub mod env;
mod error;
#[cfg(feature = "gpu")]
pub mod gpu;
pub mod linalg;
pub mod math;
pub mod memory;
pub mod model;
pub mod planar;
pub mod quadrotor;
pub mod rng;
pub mod scenario;
pub mod sim;
pub mod step;
pub mod sweep;
pub mod trajectory;

pub use batch::{ControllerKind, InitialState, Metrics, PerDrone, QuadState, RandomDisturbance, SimConfig, Status};
pub use control::lqr::LqrGain;
pub use control::{Gains, Setpoint};
pub use error::{Error, Result};
#[cfg(feature = "gpu")]
pub use gpu::GpuContext;
pub use model::presets::Preset;
pub use model::{Disturbance, Integrator, QuadParams};
pub use planar::{
    Planar, PlanarDisturbance, PlanarGains, PlanarInitialState, PlanarParams, PlanarPreset, PlanarReference, PlanarSim,
    PlanarSimBuilder,
};
pub use quadrotor::{Quadrotor, Sim, SimBuilder};
pub use sim::{BackendKind, Vehicle};
pub use trajectory::Trajectory;
