//! GPU backend tests. `layout` and `planar_layout` run on the CPU only (naga, with the
//! helpers of `wgsl`); the others need an adapter and skip with a printed reason without
//! one, unless `QUADBATCH_REQUIRE_GPU=1` (CI), where a missing adapter fails them.
#![cfg(feature = "gpu")]

mod disturbance;
mod env;
mod env_device;
mod errors;
mod layout;
mod lockstep;
mod lqr;
mod parity;
mod planar;
mod planar_layout;
mod rng;
mod rows;
mod scenario;
mod split;
mod status;
mod sweep;
mod trajectory;
mod wgsl;

use quadbatch::gpu::GpuContext;
use std::sync::{Arc, OnceLock};

/// The GPU context shared by the tests of this binary (one device, pipelines compiled
/// once), or `None` after printing why the calling test is skipped.
pub fn context() -> Option<Arc<GpuContext>> {
    static CONTEXT: OnceLock<Result<Arc<GpuContext>, String>> = OnceLock::new();
    match CONTEXT.get_or_init(|| GpuContext::new().map(Arc::new).map_err(|e| e.to_string())) {
        Ok(c) => Some(c.clone()),
        Err(reason) => {
            skip_or_fail(reason);
            None
        }
    }
}

/// Prints the skip line, or panics when `QUADBATCH_REQUIRE_GPU=1`.
pub fn skip_or_fail(reason: &str) {
    if std::env::var("QUADBATCH_REQUIRE_GPU").is_ok_and(|v| v == "1") {
        panic!("QUADBATCH_REQUIRE_GPU=1 but no GPU adapter: {reason}");
    }
    println!("skipping: no GPU adapter ({reason})");
}
