//! Host ↔ WGSL layouts: the `#[repr(C)]` types that are copied into GPU buffers, their
//! `bytemuck` impls and size asserts, and the constants the shaders share with Rust.
//!
//! Every constant here has a twin in `shaders/`; the CPU-only test `gpu::layout` in
//! `tests/gpu/` parses the shaders with naga and checks both sides agree (values, struct
//! member offsets and sizes).

use crate::batch::{ControllerKind, Metrics, QuadState, SimConfig, Status};
use crate::control::lqr::LqrGain;
use crate::control::{Gains, Reference};
use crate::model::{DroneModel, Integrator};
use crate::step::StepConstants;
use crate::trajectory::{TrajHeader, TrajSegment, TRAJ_COEFFS};

/// Invocations per workgroup of the compute entry point (WGSL: `WORKGROUP_SIZE`).
pub const WORKGROUP_SIZE: u32 = 64;

/// Name of the compute entry point in the WGSL program.
pub const ENTRY_POINT: &str = "advance_batch";

/// Name of the pipeline-overridable constant that selects the integrator.
pub const INTEGRATOR_OVERRIDE: &str = "INTEGRATOR";

/// `f32` components of the state buffer per drone (WGSL: `STATE_COMPONENTS`).
pub const STATE_COMPONENTS: u32 = 27;

/// `f32` components of the metrics buffer per drone (WGSL: `METRIC_COMPONENTS`).
pub const METRIC_COMPONENTS: u32 = 6;

/// The status codes as the shader names them (WGSL: `STATUS_*`).
pub const STATUS_CODES: [(&str, Status); 4] = [
    ("STATUS_RUNNING", Status::Running),
    ("STATUS_DIVERGED", Status::Diverged),
    ("STATUS_CRASHED", Status::Crashed),
    ("STATUS_DONE", Status::Done),
];

/// The integrator's code, the value of the WGSL override `INTEGRATOR` (WGSL:
/// `INTEGRATOR_EULER`, `INTEGRATOR_SEMI_IMPLICIT_EULER`, `INTEGRATOR_RK4`).
pub fn integrator_code(integrator: Integrator) -> u32 {
    match integrator {
        Integrator::Euler => 0,
        Integrator::SemiImplicitEuler => 1,
        Integrator::Rk4 => 2,
    }
}

/// Name of the pipeline-overridable `bool` that is true when the batch flies
/// trajectories (WGSL: `TRAJECTORY`): a setpoint batch's pipeline has no trajectory code.
pub const TRAJECTORY_OVERRIDE: &str = "TRAJECTORY";

/// Name of the pipeline-overridable `bool` that is true when the gust process runs
/// (WGSL: `GUSTS`; [`StepConstants::gust`]).
pub const GUSTS_OVERRIDE: &str = "GUSTS";

/// Name of the pipeline-overridable `bool` that is true when random impulses are drawn
/// (WGSL: `IMPULSES`; [`StepConstants::impulses`]).
pub const IMPULSES_OVERRIDE: &str = "IMPULSES";

/// Name of the pipeline-overridable `bool` that is true when some drone's model has a
/// different drag coefficient along its body x and y axes (WGSL: `ANISOTROPIC_DRAG`,
/// in both programs; the planar drone's ignores it): without it, the quadrotor's
/// derivative has no code for the drag term along body y, which a driver that runs
/// invocations as vector lanes (Mesa's llvmpipe) would otherwise execute under a lane
/// mask in every derivative.
pub const ANISOTROPIC_DRAG_OVERRIDE: &str = "ANISOTROPIC_DRAG";

/// Name of the pipeline-overridable `bool` that is true when some drone's reference has a
/// velocity (WGSL: `FF_DRAG`; the planar program ignores it): without it the cascaded
/// and LQR controllers have no code for the drag feed-forward.
pub const FF_DRAG_OVERRIDE: &str = "FF_DRAG";

/// Name of the pipeline-overridable `bool` that is true when some drone's reference has a
/// jerk, snap, yaw rate or yaw acceleration (WGSL: `FF_RATES`; the planar program
/// ignores it): without it the cascaded controller holds the thrust direction's attitude
/// with zero rates instead of running the flatness map's rates.
pub const FF_RATES_OVERRIDE: &str = "FF_RATES";

/// Name of the pipeline-overridable constant that selects the controller.
pub const CONTROLLER_OVERRIDE: &str = "CONTROLLER";

/// The controller kind's code, the value of the WGSL override `CONTROLLER` (WGSL:
/// `CONTROLLER_CASCADED`, `CONTROLLER_DIRECT`, `CONTROLLER_LQR`, `CONTROLLER_RATE`);
/// `None` for a controller the WGSL program does not implement (none today; kept for
/// kinds added on the CPU first).
pub fn controller_code(controller: ControllerKind) -> Option<u32> {
    #[allow(unreachable_patterns)] // controllers the shaders do not have yet
    match controller {
        ControllerKind::Cascaded => Some(0),
        ControllerKind::Direct => Some(1),
        ControllerKind::Lqr => Some(2),
        ControllerKind::Rate => Some(3),
        _ => None,
    }
}

/// The WGSL constant naming each controller code.
pub const CONTROLLER_CONSTANTS: [(&str, ControllerKind); 4] = [
    ("CONTROLLER_CASCADED", ControllerKind::Cascaded),
    ("CONTROLLER_DIRECT", ControllerKind::Direct),
    ("CONTROLLER_LQR", ControllerKind::Lqr),
    ("CONTROLLER_RATE", ControllerKind::Rate),
];

/// The WGSL constant naming each integrator code.
pub const INTEGRATOR_CONSTANTS: [(&str, Integrator); 3] = [
    ("INTEGRATOR_EULER", Integrator::Euler),
    ("INTEGRATOR_SEMI_IMPLICIT_EULER", Integrator::SemiImplicitEuler),
    ("INTEGRATOR_RK4", Integrator::Rk4),
];

/// How the step accesses a binding.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BindingKind {
    /// `var<uniform>`.
    Uniform,
    /// `var<storage, read>`.
    StorageRead,
    /// `var<storage, read_write>`.
    StorageReadWrite,
}

/// One binding of group 0: `(binding, WGSL variable, access)` (see `shaders/README.md`
/// for the buffers and Rust types behind them).
pub type Binding = (u32, &'static str, BindingKind);

/// Binding of the uniforms `params` ([`StepUniforms`]; WGSL: `slab.wgsl`).
pub const PARAMS_BINDING: u32 = 0;
/// Binding of the SoA state buffer `state_buf` (WGSL: `slab.wgsl`).
pub const STATE_BINDING: u32 = 4;
/// Binding of the SoA metrics buffer `metrics_buf` (WGSL: `slab.wgsl`).
pub const METRICS_BINDING: u32 = 5;
/// Binding of the status codes `status_buf` (WGSL: `slab.wgsl`).
pub const STATUS_BINDING: u32 = 6;
/// Binding of the trajectory tables `traj_buf` (WGSL: `slab.wgsl`): 8 in both programs
/// (7 is the quadrotor's `lqr_buf`, which the planar program leaves empty).
pub const TRAJ_BINDING: u32 = 8;

/// The bindings `shaders/slab.wgsl` declares, the same in both programs: the uniforms,
/// state, metrics, status and the trajectory tables, in binding order.
pub const SLAB_BINDINGS: [Binding; 5] = [
    (PARAMS_BINDING, "params", BindingKind::Uniform),
    (STATE_BINDING, "state_buf", BindingKind::StorageReadWrite),
    (METRICS_BINDING, "metrics_buf", BindingKind::StorageReadWrite),
    (STATUS_BINDING, "status_buf", BindingKind::StorageReadWrite),
    (TRAJ_BINDING, "traj_buf", BindingKind::StorageRead),
];

/// The quadrotor program's per-drone constant arrays (declared in `main.wgsl`), in the
/// order of `DeviceBatch::constants`: models, gains, references, LQR gains.
pub const CONSTANT_BINDINGS: [Binding; 4] = [
    (1, "model_buf", BindingKind::StorageRead),
    (2, "gains_buf", BindingKind::StorageRead),
    (3, "ref_buf", BindingKind::StorageRead),
    (7, "lqr_buf", BindingKind::StorageRead),
];

/// The bindings of the quadrotor program's group 0, in binding order: [`SLAB_BINDINGS`]
/// and [`CONSTANT_BINDINGS`]. Eight storage buffers: the WebGPU default limit per shader
/// stage, so a device requested with `wgpu::Limits::default()` runs the step.
pub const BINDINGS: [Binding; 9] = merge_bindings(&SLAB_BINDINGS, &CONSTANT_BINDINGS);

/// `a` and `b` in one table sorted by binding (a vehicle's program: [`SLAB_BINDINGS`]
/// and its constant arrays'); a binding that stands twice is kept once.
pub fn merge_bindings_vec(a: &[Binding], b: &[Binding]) -> Vec<Binding> {
    let mut out: Vec<Binding> = a.iter().chain(b).copied().collect();
    out.sort_by_key(|x| x.0);
    out.dedup_by_key(|x| x.0);
    out
}

/// `a` and `b` in one table sorted by binding; `N` must be their total length, and no
/// binding may stand twice (checked at compile time where the tables are constants).
pub const fn merge_bindings<const N: usize>(a: &[Binding], b: &[Binding]) -> [Binding; N] {
    assert!(a.len() + b.len() == N, "the merged binding table has the wrong length");
    let mut out: [Binding; N] = [(0, "", BindingKind::Uniform); N];
    let mut k = 0;
    while k < N {
        out[k] = if k < a.len() { a[k] } else { b[k - a.len()] };
        // Insertion sort: move the new entry down to its place.
        let mut j = k;
        while j > 0 && out[j - 1].0 >= out[j].0 {
            assert!(out[j - 1].0 != out[j].0, "a binding stands twice");
            let t = out[j - 1];
            out[j - 1] = out[j];
            out[j] = t;
            j -= 1;
        }
        k += 1;
    }
    out
}

/// Where each [`QuadState`] component lives in the state buffer: component index `c`,
/// so that drone `i` of a slab of `n` is at `state[c * n + i]`. Field order is the
/// struct's (WGSL: `STATE_POS`, `STATE_VEL`, …, the first index of each field).
pub const STATE_INDEX: QuadState<u32> = QuadState {
    pos: [0, 1, 2],
    vel: [3, 4, 5],
    quat: [6, 7, 8, 9],
    omega: [10, 11, 12],
    rotor_speed: [13, 14, 15, 16],
    rotor_cmd: [17, 18, 19, 20],
    pos_int: [21, 22, 23],
    gust: [24, 25, 26],
};

/// The WGSL constant naming the first component of each state field, with that field's
/// first index in [`STATE_INDEX`].
pub const STATE_FIELD_CONSTANTS: [(&str, u32); 8] = [
    ("STATE_POS", STATE_INDEX.pos[0]),
    ("STATE_VEL", STATE_INDEX.vel[0]),
    ("STATE_QUAT", STATE_INDEX.quat[0]),
    ("STATE_OMEGA", STATE_INDEX.omega[0]),
    ("STATE_ROTOR_SPEED", STATE_INDEX.rotor_speed[0]),
    ("STATE_ROTOR_CMD", STATE_INDEX.rotor_cmd[0]),
    ("STATE_POS_INT", STATE_INDEX.pos_int[0]),
    ("STATE_GUST", STATE_INDEX.gust[0]),
];

/// The WGSL constant naming each random stream of [`crate::step::streams`].
pub const STREAM_CONSTANTS: [(&str, u32); 5] = [
    ("STREAM_GUST", crate::step::streams::GUST),
    ("STREAM_IMPULSE_FORCE", crate::step::streams::IMPULSE_FORCE),
    ("STREAM_IMPULSE_TORQUE", crate::step::streams::IMPULSE_TORQUE),
    ("STREAM_IMPULSE_TRIGGER", crate::step::streams::IMPULSE_TRIGGER),
    ("STREAM_GUST_INIT", crate::step::streams::GUST_INIT),
];

/// Where each [`Metrics`] component lives in the metrics buffer (WGSL: `METRIC_*`).
pub const METRIC_INDEX: Metrics<u32> =
    Metrics { active_time: [0], err_sq_int: [1], err_max: [2], effort: [3], sat_time: [4], settle_time: [5] };

/// The WGSL constant naming each metric component, with its index in [`METRIC_INDEX`].
pub const METRIC_CONSTANTS: [(&str, u32); 6] = [
    ("METRIC_ACTIVE_TIME", METRIC_INDEX.active_time[0]),
    ("METRIC_ERR_SQ_INT", METRIC_INDEX.err_sq_int[0]),
    ("METRIC_ERR_MAX", METRIC_INDEX.err_max[0]),
    ("METRIC_EFFORT", METRIC_INDEX.effort[0]),
    ("METRIC_SAT_TIME", METRIC_INDEX.sat_time[0]),
    ("METRIC_SETTLE_TIME", METRIC_INDEX.settle_time[0]),
];

/// Declares a host ↔ WGSL struct of `u32`/`f32` fields and, from its one field list,
/// `FIELDS`: every field's name, byte offset and byte size, in order (what the WGSL
/// struct's members must be; the GPU tests compare them with naga).
macro_rules! layout_struct {
    ($(#[$m:meta])* pub struct $name:ident { $( $(#[$fm:meta])* pub $f:ident : $t:ty ),* $(,)? }) => {
        $(#[$m])*
        pub struct $name {
            $( $(#[$fm])* pub $f: $t, )*
        }

        impl $name {
            /// Every field as `(name, byte offset, byte size)`, in declaration order (the
            /// layout of the WGSL twin).
            pub const FIELDS: &'static [(&'static str, usize, usize)] = &[
                $( (stringify!($f), std::mem::offset_of!($name, $f), std::mem::size_of::<$t>()), )*
            ];
        }
    };
}

layout_struct! {
/// What one dispatch reads besides the buffers: the uniform at group 0, binding 0
/// (WGSL: `StepUniforms`). One per sub-batch ("slab"); counts are the slab's. The
/// `f32` settings are the bits of [`StepConstants<f32>`](crate::step::StepConstants), so
/// both backends compute with the same constants.
#[derive(Clone, Copy, Debug, Default, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
#[repr(C)]
pub struct StepUniforms {
    /// Drones in this slab.
    pub drones: u32,
    /// Length of the slab's model buffer (1 = shared, else `drones`).
    pub model_len: u32,
    /// Length of the slab's gains buffer (1 or `drones`).
    pub gains_len: u32,
    /// Length of the slab's reference buffer (1 or `drones`).
    pub ref_len: u32,
    /// Physics steps this dispatch advances.
    pub steps: u32,
    /// `first_step % ctrl_decimation`.
    pub ctrl_phase: u32,
    /// The controller runs every `ctrl_decimation` steps.
    pub ctrl_decimation: u32,
    /// Low 32 bits of `first_step + 1` (`first_step`: the global step counter before
    /// this dispatch); step `s` of the dispatch ends at `(first_step + 1 + s) · dt`.
    pub time_step_lo: u32,
    /// High 32 bits of `first_step + 1`.
    pub time_step_hi: u32,
    /// Length of the slab's LQR gain buffer (1 or `drones`; 1, a zeroed dummy, unless the
    /// controller is LQR).
    pub lqr_len: u32,
    /// Trajectory headers in the slab's trajectory buffer: 0 = no trajectory, 1 = shared,
    /// else `drones`.
    pub traj_len: u32,
    /// Word offset of the slab's first trajectory segment in its trajectory buffer
    /// (`traj_len · TRAJ_HEADER_WORDS`).
    pub traj_seg_base: u32,
    /// Low 32 bits of [`RandomDisturbance::seed`](crate::batch::RandomDisturbance).
    pub seed_lo: u32,
    /// High 32 bits of the seed.
    pub seed_hi: u32,
    /// Random-stream id of the slab's drone 0: `Batch::id_offset + slab start`
    /// (wrapping), so that every drone draws with its global id whatever the split.
    pub id_base: u32,
    /// Physics time step (s).
    pub dt: f32,
    /// Control period (s).
    pub dt_ctrl: f32,
    /// Settle band (m).
    pub settle_band: f32,
    /// Ground height (m); `f32::MIN` when disabled (the CPU's −∞: no finite height is
    /// below either).
    pub ground_z: f32,
    /// Divergence bound on ‖p‖² (m²).
    pub max_position_sq: f32,
    /// Divergence bound on |ω| per axis (rad/s).
    pub max_rate: f32,
    /// 1 if the reference's acceleration (and the drag compensation) is fed forward.
    pub ff_acc: f32,
    /// 1 if the reference's jerk, snap and yaw derivatives are fed forward.
    pub ff_high: f32,
    /// Gust decay per step `e^{−dt/τ}`.
    pub gust_a: f32,
    /// Gust innovation scale, world x (N).
    pub gust_b_x: f32,
    /// Gust innovation scale, world y (N).
    pub gust_b_y: f32,
    /// Gust innovation scale, world z (N).
    pub gust_b_z: f32,
    /// Probability of an impulse in one step, `rate · dt`.
    pub impulse_p: f32,
    /// Force per unit-normal impulse component, held over one step (N).
    pub impulse_force: f32,
    /// Torque per unit-normal impulse component, held over one step (N·m).
    pub impulse_torque: f32,
}
}

/// The per-slab counts of a dispatch's [`StepUniforms`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct SlabCounts {
    /// Drones in the slab.
    pub drones: u32,
    /// Lengths of the slab's constant buffers: models, gains, references, LQR gains.
    pub lens: [u32; 4],
    /// Trajectory headers in the slab's trajectory buffer.
    pub traj_len: u32,
    /// Word offset of the slab's first trajectory segment.
    pub traj_seg_base: u32,
    /// Random-stream id of the slab's drone 0.
    pub id_base: u32,
}

impl StepUniforms {
    /// The uniforms of one dispatch of `steps` steps starting at global step `first` on
    /// a slab: its counts, and the bits of the step constants `k` of `config` (the CPU
    /// backend's, so that both read the same numbers). The one place the fields are
    /// written on the host.
    pub fn new(slab: &SlabCounts, k: &StepConstants<f32>, config: &SimConfig, first: u64, steps: u32) -> Self {
        let decimation = config.ctrl_decimation.max(1);
        let time_step = first + 1;
        let seed = config.disturbance.seed;
        StepUniforms {
            drones: slab.drones,
            model_len: slab.lens[0],
            gains_len: slab.lens[1],
            ref_len: slab.lens[2],
            steps,
            ctrl_phase: (first % decimation as u64) as u32,
            ctrl_decimation: decimation,
            time_step_lo: time_step as u32,
            time_step_hi: (time_step >> 32) as u32,
            lqr_len: slab.lens[3],
            traj_len: slab.traj_len,
            traj_seg_base: slab.traj_seg_base,
            seed_lo: seed as u32,
            seed_hi: (seed >> 32) as u32,
            id_base: slab.id_base,
            dt: k.dt,
            dt_ctrl: k.dt_ctrl,
            settle_band: k.settle_band,
            ground_z: k.ground_z.max(f32::MIN),
            max_position_sq: k.max_position_sq,
            max_rate: k.max_rate,
            ff_acc: k.ff_acc,
            ff_high: k.ff_high,
            gust_a: k.gust_a,
            gust_b_x: k.gust_b[0],
            gust_b_y: k.gust_b[1],
            gust_b_z: k.gust_b[2],
            impulse_p: k.impulse_p,
            impulse_force: k.impulse_force,
            impulse_torque: k.impulse_torque,
        }
    }
}

/// Bytes of [`StepUniforms`].
pub const STEP_UNIFORMS_BYTES: usize = 120;
const _: () = assert!(std::mem::size_of::<StepUniforms>() == STEP_UNIFORMS_BYTES);

// ---------------------------------------------------------------------------------------
// The sweep's reduction program (`shaders/reduce.wgsl`, compiled on its own).

/// Name of the reduction program's compute entry point.
pub const REDUCE_ENTRY_POINT: &str = "reduce_sets";

/// Invocations per workgroup of the reduction (WGSL: `REDUCE_WORKGROUP_SIZE`): one per
/// drone, gain sets packed as power-of-two segments.
pub const REDUCE_WORKGROUP_SIZE: u32 = 256;

/// Most drones per gain set the device reduction sorts in one workgroup (WGSL:
/// `REDUCE_MAX_REPS`); larger gain sets are reduced on the host.
pub const REDUCE_MAX_REPS: u32 = 256;

/// Output `f32` words per gain set (WGSL: `REDUCE_OUT_WORDS`): crashed, diverged, then
/// mean, p50, p90 and max of each metric of `sweep::stats::Metric::ALL`.
pub const REDUCE_OUT_WORDS: u32 = 2 + 4 * 7;

/// The bindings of the reduction program's group 0, in binding order: the slab's model,
/// state, metrics and status buffers of the step (read only), and the per-set output.
pub const REDUCE_BINDINGS: [Binding; 6] = [
    (0, "params", BindingKind::Uniform),
    (1, "model_buf", BindingKind::StorageRead),
    (2, "state_buf", BindingKind::StorageRead),
    (3, "metrics_buf", BindingKind::StorageRead),
    (4, "status_buf", BindingKind::StorageRead),
    (5, "out_buf", BindingKind::StorageReadWrite),
];

/// The uniform of one reduction dispatch (WGSL: `ReduceUniforms`), one per slab.
#[derive(Clone, Copy, Debug, Default, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
#[repr(C)]
pub struct ReduceUniforms {
    /// Drones of the slab (the stride of its structure-of-arrays buffers).
    pub drones: u32,
    /// Gain sets of the slab (`drones / reps`).
    pub sets: u32,
    /// Drones per gain set (at most [`REDUCE_MAX_REPS`]).
    pub reps: u32,
    /// Elements of the slab's model buffer (1 = shared, else `drones`).
    pub model_len: u32,
    /// `f32` words per model element; the mass is word 0.
    pub model_stride: u32,
    /// State component of the first position coordinate.
    pub pos_component: u32,
    /// Position coordinates (3 for the quadrotor, 2 for the planar drone).
    pub dims: u32,
    /// Rotors: `Σ T_i²` at hover is `(m g)² / rotors`.
    pub rotors: f32,
    /// Target of the final error, x (m).
    pub target_x: f32,
    /// Target of the final error, y (m).
    pub target_y: f32,
    /// Target of the final error, z (m; unused for the planar drone).
    pub target_z: f32,
    /// Standard gravity (m/s²).
    pub gravity: f32,
    /// Invocations per gain set: the power of two ≥ `reps` (at most
    /// [`REDUCE_WORKGROUP_SIZE`]).
    pub segment: u32,
    /// Padding to 64 bytes.
    pub _pad1: u32,
    /// Padding.
    pub _pad2: u32,
    /// Padding.
    pub _pad3: u32,
}

/// Bytes of [`ReduceUniforms`].
pub const REDUCE_UNIFORMS_BYTES: usize = 64;
const _: () = assert!(REDUCE_MAX_REPS <= REDUCE_WORKGROUP_SIZE && REDUCE_WORKGROUP_SIZE.is_power_of_two());
const _: () = assert!(std::mem::size_of::<ReduceUniforms>() == REDUCE_UNIFORMS_BYTES);
// The reduction reads the mass as word 0 of each model element.
const _: () = assert!(std::mem::offset_of!(DroneModel<f32>, mass) == 0);

/// `u32` words of one [`TrajHeader`] in the trajectory buffer (WGSL: `TRAJ_HEADER_WORDS`).
pub const TRAJ_HEADER_WORDS: usize = 4;
/// `u32` words of one [`TrajSegment`] in the trajectory buffer, the bit patterns of its
/// `f32`s (WGSL: `TRAJ_SEGMENT_WORDS`).
pub const TRAJ_SEGMENT_WORDS: usize = 4 + 4 * TRAJ_COEFFS;
const _: () = assert!(std::mem::size_of::<TrajHeader>() == TRAJ_HEADER_WORDS * 4);
const _: () = assert!(std::mem::size_of::<TrajSegment>() == TRAJ_SEGMENT_WORDS * 4);
const _: () = assert!(std::mem::align_of::<TrajHeader>() == 4 && std::mem::align_of::<TrajSegment>() == 4);

/// Appends `header` to a trajectory buffer as its [`TRAJ_HEADER_WORDS`] words, its own
/// `first` replaced by `first`: the index within the sub-batch's segment table.
pub(crate) fn push_traj_header(words: &mut Vec<u32>, header: &TrajHeader, first: u32) {
    words.extend_from_slice(&[first, header.count, header.has_yaw, header.pad]);
}

/// Appends `segment` to a trajectory buffer as its [`TRAJ_SEGMENT_WORDS`] words (the
/// `f32` bit patterns, in field order).
pub(crate) fn push_traj_segment(words: &mut Vec<u32>, segment: &TrajSegment) {
    words.extend_from_slice(&[
        segment.t_start.to_bits(),
        segment.t_end.to_bits(),
        segment.inv_duration.to_bits(),
        segment.pad.to_bits(),
    ]);
    for axis in &segment.coeffs {
        words.extend(axis.iter().map(|c| c.to_bits()));
    }
}

/// Number of `f32` in a [`DroneModel`] (WGSL: `DRONE_MODEL_FLOATS`).
pub const DRONE_MODEL_FLOATS: usize = 55;
/// Number of `f32` in a [`Gains`].
pub const GAINS_FLOATS: usize = 18;
/// Number of `f32` in a [`Reference`].
pub const REFERENCE_FLOATS: usize = 19;
/// Number of `f32` in an [`LqrGain`] (4 × 12, row-major).
pub const LQR_GAIN_FLOATS: usize = 48;
const _: () = assert!(std::mem::size_of::<DroneModel<f32>>() == DRONE_MODEL_FLOATS * 4);
const _: () = assert!(std::mem::size_of::<Gains<f32>>() == GAINS_FLOATS * 4);
const _: () = assert!(std::mem::size_of::<Reference<f32>>() == REFERENCE_FLOATS * 4);
const _: () = assert!(std::mem::size_of::<LqrGain<f32>>() == LQR_GAIN_FLOATS * 4);
const _: () = assert!(std::mem::align_of::<LqrGain<f32>>() == 4);
const _: () = assert!(std::mem::align_of::<DroneModel<f32>>() == 4 && std::mem::align_of::<Gains<f32>>() == 4);
const _: () = assert!(std::mem::align_of::<Reference<f32>>() == 4 && std::mem::align_of::<StepUniforms>() == 4);
const _: () =
    assert!(STATE_INDEX.gust[2] + 1 == STATE_COMPONENTS && METRIC_INDEX.settle_time[0] + 1 == METRIC_COMPONENTS);

// SAFETY: `DroneModel<f32>`, `Gains<f32>`, `Reference<f32>` and `LqrGain<f32>` are
// `#[repr(C)]` structs of `f32`s and `[f32; K]` (or `[[f32; K]; M]`) arrays only (sizes
// asserted above: no padding), so every bit pattern is valid and there are no
// uninitialized bytes.
unsafe impl bytemuck::Zeroable for DroneModel<f32> {}
// SAFETY: see above.
unsafe impl bytemuck::Pod for DroneModel<f32> {}
// SAFETY: see above.
unsafe impl bytemuck::Zeroable for Gains<f32> {}
// SAFETY: see above.
unsafe impl bytemuck::Pod for Gains<f32> {}
// SAFETY: see above.
unsafe impl bytemuck::Zeroable for Reference<f32> {}
// SAFETY: see above.
unsafe impl bytemuck::Pod for Reference<f32> {}
// SAFETY: see above.
unsafe impl bytemuck::Zeroable for LqrGain<f32> {}
// SAFETY: see above.
unsafe impl bytemuck::Pod for LqrGain<f32> {}
