//! The physical model: rotors, actuation matrix, rigid-body dynamics, integrators and
//! vehicle presets. Pure math, generic over [`Real`](crate::math::Real); no rayon, no wgpu.

mod derived;
mod dynamics;
mod mixer;
mod params;
pub mod presets;
mod rotor;

pub use derived::{DroneModel, DRONE_MODEL_FLOATS};
pub use dynamics::{derivative, integrate, BodyDerivative, Integrator, RigidBody, Wrench, GRAVITY};
pub use mixer::{Mixer, RotorLayout, Spin};
pub use params::{Disturbance, QuadParams, Rotor};
pub use rotor::{lag_factor, rotor_lag, speed_from_thrust, thrust_from_speed};
