//! The planar (2-D) drone: parameters and preset, actuation, dynamics and integrators,
//! the differential-flatness map, the flatness-based cascaded controller and one physics
//! step (equations: `docs/model.md`, "Planar drone").
//!
//! Conventions: state `[px, py, vx, vy, θ, ω]`, inputs `[T, τ]`, body axes
//! `x_b = [cos θ, sin θ]`, `y_b = [−sin θ, cos θ]`, gravity `[0, −g]`, thrust along body
//! +y; rotor 1 at `−arm`, rotor 2 at `+arm` on body x, so `τ = arm (T2 − T1)`
//! ([`model`](PlanarModel) docs derive it).
//!
//! Everything that runs in the step is generic over [`Real`](crate::math::Real) and
//! branch-free, as in the quadrotor modules: the same source runs on `f32` (the twin of
//! the WGSL shaders `shaders/planar_*.wgsl`), `f64` (host checks) and `Lanes` (16 drones). Since `Real` has no
//! trigonometry, [`sin_cos`] and [`atan2`] are polynomial, branch-free, and `θ` is kept
//! in `[−π, π]` by the integrator. Host-only functions (the `f64` flatness map) are
//! marked as such. Per-drone constants ([`PlanarModel`], [`PlanarGains`],
//! [`PlanarReference`]) are `#[repr(C)]` rows of `f32` with their sizes asserted.
//!
//! A batch of planar drones is a [`PlanarSim`] (built by [`PlanarSimBuilder`], advanced
//! on the CPU backend in lane groups like the quadrotor's, or on the GPU backend by
//! the quadrotor's slab machinery running the planar WGSL program; its docs say how
//! [`SimConfig`](crate::SimConfig) — random gusts and impulses included — and
//! trajectories read for the planar drone).

mod angle;
mod control;
mod cpu;
mod dynamics;
mod edit;
mod flatness;
#[cfg(feature = "gpu")]
mod gpu;
#[cfg(feature = "gpu")]
pub mod layout;
mod model;
mod params;
mod sim;
mod state;
mod step;

pub use angle::{atan2, sin_cos, wrap_angle, MAX_REDUCED_ANGLE};
pub use control::{
    planar_allocate, planar_attitude_control, planar_attitude_error, planar_control, planar_position_control,
    planar_rate_control, PlanarControlOutput, PlanarGains, PlanarReference, PLANAR_GAINS_FLOATS,
    PLANAR_REFERENCE_FLOATS,
};
pub use dynamics::{body_axes, planar_derivative, planar_integrate, PlanarBody, PlanarDerivative, PlanarWrench};
pub use flatness::{
    flat_to_state, planar_flat_feedforward, state_to_flat, PlanarFeedforward, PlanarFlatState, MIN_THRUST_ACC,
};
pub use model::{actuation_inverse, actuation_matrix, PlanarModel, PLANAR_MODEL_FLOATS};
pub use params::{PlanarDisturbance, PlanarParams, PlanarPreset};
pub use sim::{
    footprint, planar_trajectory_reference, Planar, PlanarConstants, PlanarInitialState, PlanarSim, PlanarSimBuilder,
};
pub use state::{PlanarState, PLANAR_STATE_FLOATS};
pub use step::{apply_planar_feedforward, planar_step, PlanarController};
