//! Structure-of-arrays state ([`QuadState`]), per-drone [`Metrics`] and [`Status`].
//!
//! Both structs are generic over the storage of one component: [`Column`] on the host
//! (the default: one contiguous array per component, what observations are read from),
//! `&mut [f32]` for a chunk handed to a worker thread, [`Lanes`](crate::math::Lanes)
//! for a lane group of drones in registers, `f32` for one drone.

use super::Column;
use crate::error::{check_finite, Result};
use crate::math::{Quat, Real, Vec3};
use crate::model::RigidBody;
use serde::{Deserialize, Serialize};

macro_rules! soa_struct {
    ($(#[$m:meta])* pub struct $name:ident { $( $(#[$fm:meta])* pub $f:ident : $k:tt ),* $(,)? }) => {
        $(#[$m])*
        #[derive(Clone, Copy, Debug, PartialEq)]
        #[repr(C)] // one layout over `Lanes` and over the CPU backend's register types
        pub struct $name<S = Column> {
            $( $(#[$fm])* pub $f: [S; $k], )*
        }

        impl<R: Real> $name<R> {
            /// Where `mask` is set, takes the components of `other`; elsewhere keeps its own.
            ///
            /// When every lane takes `other`, as in nearly every step of a batch that
            /// flies, this is a plain copy behind a branch: the processor predicts the
            /// branch and starts the next step on `other` without waiting for the mask
            /// (the end of a step's finite and bounds checks), where a blend would wait.
            #[inline(always)]
            pub fn select_from(&mut self, mask: R::Mask, other: &Self) {
                if !R::any(!mask) {
                    *self = *other;
                    return;
                }
                $( crate::unroll!($k, |k| self.$f[k] = R::select(mask, other.$f[k], self.$f[k])); )*
            }
        }

        impl<S> $name<S> {
            /// Every component set to `value`.
            #[inline(always)]
            pub fn splat(value: S) -> Self
            where
                S: Copy,
            {
                $name { $( $f: [value; $k], )* }
            }

            /// Calls `f` on every component, in declaration order. Plain loops (no
            /// `array::map`, which is not always inlined into the CPU backend's
            /// instruction-set variants of the chunk loop).
            #[inline(always)]
            pub fn for_each(&self, mut f: impl FnMut(&S)) {
                $( for s in self.$f.iter() { f(s); } )*
            }

            /// Applies `f` to every component array by reference.
            #[inline(always)]
            pub fn map<'a, T>(&'a self, mut f: impl FnMut(&'a S) -> T) -> $name<T> {
                $name { $( $f: self.$f.each_ref().map(&mut f), )* }
            }

            /// Applies `f` to every component array by mutable reference.
            #[inline(always)]
            pub fn map_mut<'a, T>(&'a mut self, mut f: impl FnMut(&'a mut S) -> T) -> $name<T> {
                $name { $( $f: self.$f.each_mut().map(&mut f), )* }
            }

            /// Calls `f` on every pair of matching components of `self` and `other`.
            #[inline(always)]
            pub fn zip_with<T>(&mut self, other: &$name<T>, mut f: impl FnMut(&mut S, &T)) {
                $( for (a, b) in self.$f.iter_mut().zip(other.$f.iter()) { f(a, b); } )*
            }

            /// Every component with its name, e.g. `("pos[2]", z)`.
            pub fn components(&self) -> Vec<(String, &S)> {
                let mut out = Vec::new();
                $( for (k, s) in self.$f.iter().enumerate() {
                    out.push((if $k == 1 { stringify!($f).to_string() } else { format!("{}[{}]", stringify!($f), k) }, s));
                } )*
                out
            }
        }
    };
}

soa_struct! {
    /// The state of every drone, one array per component (structure of arrays).
    pub struct QuadState {
        /// Position, world frame (m): `pos[axis][drone]`.
        pub pos: 3,
        /// Velocity, world frame (m/s).
        pub vel: 3,
        /// Attitude body → world, unit quaternion `[x, y, z, w]`.
        pub quat: 4,
        /// Angular velocity, body frame (rad/s).
        pub omega: 3,
        /// Actual rotor speeds (rad/s), after the first-order lag.
        pub rotor_speed: 4,
        /// Commanded rotor speeds (rad/s), held between controller updates.
        pub rotor_cmd: 4,
        /// Integral of the position error (m·s), for the controller's I term.
        pub pos_int: 3,
        /// Gust force, world frame (N): the state of the random gust process of
        /// [`RandomDisturbance`](crate::batch::RandomDisturbance) (zero when gusts are off).
        pub gust: 3,
    }
}

soa_struct! {
    /// Per-drone metrics, accumulated inside the step while the drone is running.
    pub struct Metrics {
        /// Time flown while running (s).
        pub active_time: 1,
        /// `∫ ‖p − p_d‖² dt` (m²·s); RMS error is `sqrt(err_sq_int / active_time)`.
        pub err_sq_int: 1,
        /// Largest position error seen (m).
        pub err_max: 1,
        /// Control effort `∫ Σ_i T_i² dt` over the actual rotor thrusts (N²·s).
        pub effort: 1,
        /// Time during which a rotor command was clamped at a limit (s), counted per
        /// control period.
        pub sat_time: 1,
        /// Settle time: end of the last step whose position error exceeded the settle
        /// band (s); 0 if it never did.
        pub settle_time: 1,
    }
}

/// Bytes of state, metrics and status per drone (excluding per-drone parameters).
pub const STATE_BYTES_PER_DRONE: usize = 4 * (27 + METRIC_FLOATS + 1);

/// `f32` components of [`Metrics`] per drone.
pub const METRIC_FLOATS: usize = 6;

impl QuadState {
    /// `n` drones, all components zero (not a valid attitude: fill it in).
    pub fn zeros(n: usize) -> Self {
        let mut column = Column::zeros_in_slots(n, 0);
        QuadState::<()>::shape().map(|_| column())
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
    pub fn drone(&self, i: usize) -> QuadState<f32> {
        self.map(|v| v[i])
    }

    /// Overwrites drone `i` with `s`.
    pub fn set_drone(&mut self, i: usize, s: &QuadState<f32>) {
        self.zip_with(s, |v, x| v[i] = *x);
    }
}

impl QuadState<()> {
    fn shape() -> Self {
        QuadState {
            pos: [(); 3],
            vel: [(); 3],
            quat: [(); 4],
            omega: [(); 3],
            rotor_speed: [(); 4],
            rotor_cmd: [(); 4],
            pos_int: [(); 3],
            gust: [(); 3],
        }
    }
}

impl<R: Real> QuadState<R> {
    /// The rigid-body part.
    #[inline(always)]
    pub fn body(&self) -> RigidBody<R> {
        RigidBody {
            pos: Vec3::from_array(self.pos),
            vel: Vec3::from_array(self.vel),
            quat: Quat::new(self.quat[0], self.quat[1], self.quat[2], self.quat[3]),
            omega: Vec3::from_array(self.omega),
        }
    }

    /// Replaces the rigid-body part.
    #[inline(always)]
    pub fn set_body(&mut self, b: &RigidBody<R>) {
        self.pos = b.pos.to_array();
        self.vel = b.vel.to_array();
        self.quat = [b.quat.x, b.quat.y, b.quat.z, b.quat.w];
        self.omega = b.omega.to_array();
    }
}

/// The [`Column`] slot of the first metric: after the 27 state components.
const METRIC_SLOT: usize = 27;

impl Metrics {
    /// Metrics of `n` drones, all zero.
    pub fn zeros(n: usize) -> Self {
        let mut column = Column::zeros_in_slots(n, METRIC_SLOT);
        Metrics {
            active_time: [column()],
            err_sq_int: [column()],
            err_max: [column()],
            effort: [column()],
            sat_time: [column()],
            settle_time: [column()],
        }
    }

    /// RMS position error of drone `i` over the time it ran (m); 0 before the first step.
    pub fn rms_error(&self, i: usize) -> f32 {
        let t = self.active_time[0][i];
        if t > 0.0 {
            (self.err_sq_int[0][i] / t).sqrt()
        } else {
            0.0
        }
    }

    /// The metrics of drone `i`.
    pub fn drone(&self, i: usize) -> Metrics<f32> {
        self.map(|v| v[i])
    }
}

/// What has become of a drone. Once not [`Status::Running`], a drone is frozen: its
/// state and metrics stop changing.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[repr(u32)]
#[serde(rename_all = "lowercase")]
pub enum Status {
    /// Flying normally.
    Running = 0,
    /// A state or command became non-finite, or exceeded the position/rate bounds.
    Diverged = 1,
    /// Went below the ground plane.
    Crashed = 2,
    /// Finished its episode (set by the caller).
    Done = 3,
}

impl Status {
    /// The status for a stored code (unknown codes read as `Diverged`).
    pub fn from_code(code: u32) -> Status {
        match code {
            0 => Status::Running,
            2 => Status::Crashed,
            3 => Status::Done,
            _ => Status::Diverged,
        }
    }

    /// Lower-case name.
    pub fn name(self) -> &'static str {
        match self {
            Status::Running => "running",
            Status::Diverged => "diverged",
            Status::Crashed => "crashed",
            Status::Done => "done",
        }
    }
}

/// Initial state of a drone.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct InitialState {
    /// Position, world frame (m).
    pub position: [f32; 3],
    /// Velocity, world frame (m/s).
    pub velocity: [f32; 3],
    /// Attitude body → world, quaternion `[x, y, z, w]` (normalized when loaded).
    pub attitude: [f32; 4],
    /// Angular velocity, body frame (rad/s).
    pub omega: [f32; 3],
}

impl Default for InitialState {
    fn default() -> Self {
        InitialState { position: [0.0; 3], velocity: [0.0; 3], attitude: [0.0, 0.0, 0.0, 1.0], omega: [0.0; 3] }
    }
}

impl InitialState {
    /// At rest, level, at `position` (m): an array or anything that converts into one,
    /// such as a `glam::Vec3`.
    ///
    /// ```
    /// use quadbatch::InitialState;
    /// let s = InitialState::at(glam::Vec3::new(0.0, 0.0, 1.0)).with_attitude(glam::Quat::from_rotation_z(0.5));
    /// assert_eq!(s.position, [0.0, 0.0, 1.0]);
    /// assert_eq!(InitialState::at([0.0, 0.0, 1.0]), InitialState::at(glam::Vec3::Z));
    /// ```
    pub fn at(position: impl Into<[f32; 3]>) -> Self {
        InitialState { position: position.into(), ..Default::default() }
    }

    /// The same state with velocity `velocity` (m/s, world frame).
    pub fn with_velocity(self, velocity: impl Into<[f32; 3]>) -> Self {
        InitialState { velocity: velocity.into(), ..self }
    }

    /// The same state with attitude `attitude` (body → world, quaternion `[x, y, z, w]`,
    /// e.g. a `glam::Quat`).
    pub fn with_attitude(self, attitude: impl Into<[f32; 4]>) -> Self {
        InitialState { attitude: attitude.into(), ..self }
    }

    /// The same state with body rates `omega` (rad/s, body frame).
    pub fn with_omega(self, omega: impl Into<[f32; 3]>) -> Self {
        InitialState { omega: omega.into(), ..self }
    }

    /// Checks that every component is finite and the attitude is not the zero quaternion.
    pub fn validate(&self, field: &str) -> Result<()> {
        for k in 0..3 {
            check_finite(format_args!("{field}.position[{k}]"), self.position[k])?;
            check_finite(format_args!("{field}.velocity[{k}]"), self.velocity[k])?;
            check_finite(format_args!("{field}.omega[{k}]"), self.omega[k])?;
        }
        for k in 0..4 {
            check_finite(format_args!("{field}.attitude[{k}]"), self.attitude[k])?;
        }
        let n: f32 = self.attitude.iter().map(|x| x * x).sum();
        if n < 1e-12 {
            return Err(crate::Error::invalid(
                format!("{field}.attitude"),
                "[0, 0, 0, 0]",
                "a non-zero quaternion [x, y, z, w]",
            ));
        }
        Ok(())
    }
}
