//! Polynomial trajectories (notes §3.3): the 9-coefficient rest-to-rest polynomial and
//! minimum-snap piecewise polynomials through waypoints, solved on the host.
//!
//! Sampling them inside the step and the flatness feed-forward are not wired into the
//! batch yet; these are the host-side solvers.

mod min_snap;
mod polynomial;

pub use min_snap::{min_snap, Boundary, MinSnapTrajectory};
pub use polynomial::{octic_rest_to_rest, Polynomial};
