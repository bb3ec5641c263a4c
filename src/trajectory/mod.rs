//! Polynomial trajectories (`docs/model.md`, "Trajectories"): the 9-coefficient
//! rest-to-rest polynomial and minimum-snap piecewise polynomials through waypoints
//! (Mellinger & Kumar 2011; Richter, Bry & Roy 2016), solved on the host.
//!
//! [`Trajectory`] is what a batch flies: the segments in a coefficient layout that both
//! backends sample inside the step (position through snap, held at the end).

mod min_snap;
mod polynomial;
mod sampled;

pub use min_snap::{min_snap, Boundary, MinSnapTrajectory, MAX_WAYPOINTS};
pub use polynomial::{octic_rest_to_rest, Polynomial};
pub use sampled::{
    find_segment, held_factor, poly_derivatives, sample_position, sample_segment, seg_tau, TrajHeader, TrajSample,
    TrajSegment, Trajectory, MAX_LAPS, TRAJ_COEFFS,
};
