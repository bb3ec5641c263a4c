//! Monte-Carlo gain sweeps: determinism, sharding, hand-checkable rankings, spec errors,
//! planar sweeps, and the `sweep` / `merge` commands end to end (CPU ↔ GPU agreement is
//! in `gpu::sweep`).

mod commands;
mod determinism;
mod planar;
mod ranking;
mod spec;
