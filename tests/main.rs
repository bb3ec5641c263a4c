//! One integration-test binary; each module is one area.
#![allow(clippy::needless_range_loop)] // tests index several parallel arrays at once

mod cli;
mod common;
mod control;
mod determinism;
mod disturbance;
mod engine;
mod env;
mod errors;
mod flatness;
mod gpu;
mod lqr;
mod physics;
mod planar;
mod robust;
mod scenario;
mod sweep;
mod trajectory;
