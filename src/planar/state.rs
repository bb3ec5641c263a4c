//! Structure-of-arrays state of planar drones ([`PlanarState`]).
//!
//! Written by hand in the shape `soa_struct!` (src/batch/state.rs) generates — the same
//! methods, one `[S; k]` per component — because that macro is private to `batch::state`
//! and its `unroll!` has no arm for 2-component fields. Generic over the storage of one
//! component: [`Column`] on the host, `&mut [f32]` for a worker's chunk, `Lanes` in
//! registers, `f32` / `f64` for one drone.

use super::{PlanarBody, PlanarParams};
use crate::batch::Column;
use crate::math::Real;

/// The state of every planar drone, one array per component.
#[derive(Clone, Copy, Debug, PartialEq)]
#[repr(C)] // one layout over `Lanes` and over the CPU backend's register types
pub struct PlanarState<S = Column> {
    /// Position, world frame (m): `pos[axis][drone]`.
    pub pos: [S; 2],
    /// Velocity, world frame (m/s).
    pub vel: [S; 2],
    /// Attitude θ (rad), in `[−π, π]` after every step.
    pub theta: [S; 1],
    /// Angular velocity θ̇ (rad/s).
    pub omega: [S; 1],
    /// Actual rotor thrusts (N), after the first-order lag: `[T1, T2]`.
    pub thrust: [S; 2],
    /// Commanded rotor thrusts (N), held between controller updates.
    pub thrust_cmd: [S; 2],
    /// Integral of the position error (m·s), for the controller's I term.
    pub pos_int: [S; 2],
    /// Random gust force, world frame (N): the state of the Ornstein–Uhlenbeck gust
    /// process (`config.disturbance`; zero when gusts are off), x and y.
    pub gust: [S; 2],
}

/// Number of components (values per drone) of a [`PlanarState`].
pub const PLANAR_STATE_FLOATS: usize = 14;

impl<R: Real> PlanarState<R> {
    /// Where `mask` is set, takes the components of `other`; elsewhere keeps its own
    /// (a plain copy when every lane takes `other`, as `QuadState::select_from`).
    #[inline(always)]
    pub fn select_from(&mut self, mask: R::Mask, other: &Self) {
        if !R::any(!mask) {
            *self = *other;
            return;
        }
        macro_rules! sel {
            ($f:ident, $k:expr) => {
                self.$f[$k] = R::select(mask, other.$f[$k], self.$f[$k])
            };
        }
        sel!(pos, 0);
        sel!(pos, 1);
        sel!(vel, 0);
        sel!(vel, 1);
        sel!(theta, 0);
        sel!(omega, 0);
        sel!(thrust, 0);
        sel!(thrust, 1);
        sel!(thrust_cmd, 0);
        sel!(thrust_cmd, 1);
        sel!(pos_int, 0);
        sel!(pos_int, 1);
        sel!(gust, 0);
        sel!(gust, 1);
    }

    /// The rigid-body part.
    #[inline(always)]
    pub fn body(&self) -> PlanarBody<R> {
        PlanarBody { pos: self.pos, vel: self.vel, theta: self.theta[0], omega: self.omega[0] }
    }

    /// Replaces the rigid-body part.
    #[inline(always)]
    pub fn set_body(&mut self, b: &PlanarBody<R>) {
        self.pos = b.pos;
        self.vel = b.vel;
        self.theta = [b.theta];
        self.omega = [b.omega];
    }
}

impl<S> PlanarState<S> {
    /// Applies `f` to every component array by reference.
    pub fn map<'a, T>(&'a self, mut f: impl FnMut(&'a S) -> T) -> PlanarState<T> {
        PlanarState {
            pos: self.pos.each_ref().map(&mut f),
            vel: self.vel.each_ref().map(&mut f),
            theta: self.theta.each_ref().map(&mut f),
            omega: self.omega.each_ref().map(&mut f),
            thrust: self.thrust.each_ref().map(&mut f),
            thrust_cmd: self.thrust_cmd.each_ref().map(&mut f),
            pos_int: self.pos_int.each_ref().map(&mut f),
            gust: self.gust.each_ref().map(&mut f),
        }
    }

    /// Applies `f` to every component array by mutable reference.
    pub fn map_mut<'a, T>(&'a mut self, mut f: impl FnMut(&'a mut S) -> T) -> PlanarState<T> {
        PlanarState {
            pos: self.pos.each_mut().map(&mut f),
            vel: self.vel.each_mut().map(&mut f),
            theta: self.theta.each_mut().map(&mut f),
            omega: self.omega.each_mut().map(&mut f),
            thrust: self.thrust.each_mut().map(&mut f),
            thrust_cmd: self.thrust_cmd.each_mut().map(&mut f),
            pos_int: self.pos_int.each_mut().map(&mut f),
            gust: self.gust.each_mut().map(&mut f),
        }
    }

    /// Calls `f` on every pair of matching components of `self` and `other`.
    #[inline(always)]
    pub fn zip_with<T>(&mut self, other: &PlanarState<T>, mut f: impl FnMut(&mut S, &T)) {
        macro_rules! pairs {
            ($($f:ident),*) => {$(
                for (a, b) in self.$f.iter_mut().zip(&other.$f) {
                    f(a, b);
                }
            )*};
        }
        pairs!(pos, vel, theta, omega, thrust, thrust_cmd, pos_int, gust);
    }

    /// Every component set to `value`.
    #[inline(always)]
    pub fn splat(value: S) -> Self
    where
        S: Copy,
    {
        PlanarState {
            pos: [value; 2],
            vel: [value; 2],
            theta: [value; 1],
            omega: [value; 1],
            thrust: [value; 2],
            thrust_cmd: [value; 2],
            pos_int: [value; 2],
            gust: [value; 2],
        }
    }

    /// Calls `f` on every component, in declaration order.
    #[inline(always)]
    pub fn for_each(&self, mut f: impl FnMut(&S)) {
        macro_rules! each {
            ($($f:ident),*) => {$(
                for s in self.$f.iter() {
                    f(s);
                }
            )*};
        }
        each!(pos, vel, theta, omega, thrust, thrust_cmd, pos_int, gust);
    }

    /// Every component with its name, e.g. `("pos[1]", y)`, `("theta", θ)`.
    pub fn components(&self) -> Vec<(String, &S)> {
        let groups: [(&str, &[S]); 8] = [
            ("pos", &self.pos),
            ("vel", &self.vel),
            ("theta", &self.theta),
            ("omega", &self.omega),
            ("thrust", &self.thrust),
            ("thrust_cmd", &self.thrust_cmd),
            ("pos_int", &self.pos_int),
            ("gust", &self.gust),
        ];
        let mut out = Vec::with_capacity(PLANAR_STATE_FLOATS);
        for (name, arr) in groups {
            for (k, s) in arr.iter().enumerate() {
                out.push((if arr.len() == 1 { name.to_string() } else { format!("{name}[{k}]") }, s));
            }
        }
        out
    }
}

impl PlanarState {
    /// `n` drones, all components zero (level, at the origin, rotors off).
    pub fn zeros(n: usize) -> Self {
        let mut column = Column::zeros_in_slots(n, 0);
        PlanarState::<f32>::default().map(|_| column())
    }

    /// Number of drones.
    pub fn len(&self) -> usize {
        self.pos[0].len()
    }

    /// True if the batch is empty.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The state of drone `i` (panics if out of range).
    pub fn drone(&self, i: usize) -> PlanarState<f32> {
        self.map(|v| v[i])
    }

    /// Overwrites drone `i` with `s`.
    pub fn set_drone(&mut self, i: usize, s: &PlanarState<f32>) {
        self.zip_with(s, |v, x| v[i] = *x);
    }
}

impl PlanarState<f32> {
    /// One drone at rest at `pos` (m) with attitude `theta` (rad, wrapped into `(−π, π]`),
    /// both rotors commanded to and producing the hover thrust `m g / 2` of `params`, no gust.
    pub fn at_rest(pos: [f32; 2], theta: f32, params: &PlanarParams) -> Self {
        let hover = params.hover_thrust_per_rotor();
        use std::f64::consts::{PI, TAU};
        let t = theta as f64;
        let wrapped = t - TAU * ((t - PI) / TAU).ceil();
        PlanarState {
            pos,
            vel: [0.0; 2],
            theta: [wrapped as f32],
            omega: [0.0],
            thrust: [hover; 2],
            thrust_cmd: [hover; 2],
            pos_int: [0.0; 2],
            gust: [0.0; 2],
        }
    }
}

impl Default for PlanarState<f32> {
    fn default() -> Self {
        PlanarState {
            pos: [0.0; 2],
            vel: [0.0; 2],
            theta: [0.0],
            omega: [0.0],
            thrust: [0.0; 2],
            thrust_cmd: [0.0; 2],
            pos_int: [0.0; 2],
            gust: [0.0; 2],
        }
    }
}
