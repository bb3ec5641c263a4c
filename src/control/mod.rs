//! Controllers (pure math, generic over [`Real`](crate::math::Real)).

mod cascaded;
pub mod flatness;
pub mod lqr;

pub use cascaded::{
    allocate, attitude_control, attitude_error, attitude_hold, body_torque, cascaded_control, desired_attitude,
    position_control, rate_control, reference_attitude, ControlOutput, FeedForwardTerms, Gains, Reference, Setpoint,
};
pub use flatness::{attitude_reference, flat_to_state, thrust_direction, AttitudeReference, FlatOutput, FlatState};
