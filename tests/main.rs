//! One integration-test binary; each module is one area.

mod common;
mod cli;
mod control;
mod determinism;
mod errors;
mod gpu;
mod physics;
