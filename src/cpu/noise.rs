//! The random draws of one step for a lane group of drones: gust innovations and impulses from the
//! counter-based generator ([`crate::rng`]), keyed per drone, on the streams of
//! [`crate::rng::streams`]; each vehicle draws the axes it has ([`NoiseAxes`]).

use crate::math::{Lanes, Real};
use crate::rng::{hash_step_lanes, normal_fast_lanes, streams};
use crate::step::{StepConstants, StepNoise};

/// How many components of each noise vector a vehicle draws: the quadrotor all three,
/// the planar drone gust and force x, y and the first torque component (its one axis).
/// The components not drawn are zero.
#[derive(Clone, Copy, Debug)]
pub struct NoiseAxes {
    /// Gust innovations drawn (streams `GUST`, `GUST + 1`, …).
    pub gust: usize,
    /// Force-impulse components drawn.
    pub force: usize,
    /// Torque-impulse components drawn.
    pub torque: usize,
}

impl NoiseAxes {
    /// The quadrotor's: every axis.
    pub const QUAD: NoiseAxes = NoiseAxes { gust: 3, force: 3, torque: 3 };
    /// The planar drone's: x and y of the gust and the force, the first torque component.
    pub const PLANAR: NoiseAxes = NoiseAxes { gust: 2, force: 2, torque: 1 };
}

/// The random draws of one step for `W` drones (only the enabled processes, and only the
/// components of `axes`, are drawn; each drawn component is exactly what the quadrotor
/// draws for it).
#[inline(always)]
pub(crate) fn draw_noise<const W: usize>(
    keys: &[u32; W],
    step: u32,
    k: &StepConstants<Lanes<W>>,
    axes: NoiseAxes,
) -> StepNoise<Lanes<W>> {
    let mut noise = StepNoise::zero();
    let normal = |n: usize, base: u32| normals(keys, step, n, base);
    if k.gust {
        noise.gust = normal(axes.gust, streams::GUST);
    }
    if k.impulses {
        let h = hash_step_lanes(keys, step, streams::IMPULSE_TRIGGER);
        let u = Lanes::from_fn(|l| (h[l] >> 8) as f32 * (1.0 / 16_777_216.0));
        noise.impulse_on = Lanes::select(u.lt(k.impulse_p), Lanes::one(), Lanes::zero());
        noise.impulse_force = normal(axes.force, streams::IMPULSE_FORCE);
        noise.impulse_torque = normal(axes.torque, streams::IMPULSE_TORQUE);
    }
    noise
}

/// Normal streams `base`, `base + 1`, … for the first `n` of three components (the
/// others zero). A function rather than a closure: a closure cannot be marked
/// `#[inline(always)]`, and LLVM left this one (the bulk of the step's hashing) out of
/// line, where it ran in baseline SSE2 code instead of the AVX2 or AVX-512 step's.
#[inline(always)]
fn normals<const W: usize>(keys: &[u32; W], step: u32, n: usize, base: u32) -> [Lanes<W>; 3] {
    let mut out = [Lanes::zero(); 3];
    for (a, slot) in out.iter_mut().enumerate().take(n) {
        *slot = normal_fast_lanes(keys, step, base + a as u32);
    }
    out
}
