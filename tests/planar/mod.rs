//! The planar drone: its model, flatness and controller against closed forms, finite
//! differences and an independent f64 simulation; the batch ([`PlanarSim`]) against
//! scalar loops; gusts; planar scenarios through the command line.
//!
//! [`PlanarSim`]: quadbatch::planar::PlanarSim

mod batch;
mod control;
mod flatness;
mod gusts;
mod lanes;
mod model;
mod scenario;
