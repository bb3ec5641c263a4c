// requires: (none)
//
// Twin of `reduce_host` in `src/sweep/stats.rs`: the sweep's reduction per gain set, on
// the device. A program of its own (not concatenated with the step's files). A gain set
// of `params.reps` consecutive drones of a slab is one segment of `params.segment`
// invocations (the power of two ≥ reps) of a 256-invocation workgroup, one invocation
// per drone. Each invocation reads its drone's status, metrics, position and mass; the
// segment counts crashed and diverged drones, then for each of the seven metrics of
// `Metric::ALL` sorts the survivors' values in workgroup memory (a bitonic network on
// order-preserving integer keys, failed drones last), picks p50 / p90 / max by nearest
// rank and sums the sorted survivors by a tree for the mean. Output (`f32`) per set at
// `out_buf[set * REDUCE_OUT_WORDS ..]`: crashed, diverged, then mean / p50 / p90 / max per
// metric. Layout and bindings: `shaders/README.md`, `src/gpu/layout.rs`
// (`ReduceUniforms`, `REDUCE_BINDINGS`).
//
// The data stay in workgroup memory rather than a per-invocation private array: an
// earlier one-invocation-per-set insertion sort in a 256-entry private array gave wrong
// means on lavapipe at 256 drones per set.

/// Invocations per workgroup of the reduction (and the most drones per gain set).
const REDUCE_WORKGROUP_SIZE: u32 = 256u;
/// Most drones per gain set (one workgroup; the host falls back beyond).
const REDUCE_MAX_REPS: u32 = 256u;
/// Metrics per drone (`Metric::ALL`, in its order).
const REDUCE_METRICS: u32 = 7u;
/// Output words per gain set: crashed, diverged, then mean, p50, p90, max per metric.
const REDUCE_OUT_WORDS: u32 = 30u;
/// The sort key of a failed (or absent) drone: after every survivor's.
const REDUCE_KEY_FAILED: u32 = 0xffffffffu;

// The step's status codes and metric components (`step.wgsl`), repeated here because
// this program is compiled on its own; `tests/gpu/layout.rs` checks they agree.
const REDUCE_STATUS_DIVERGED: u32 = 1u;
const REDUCE_STATUS_CRASHED: u32 = 2u;
const REDUCE_METRIC_ACTIVE_TIME: u32 = 0u;
const REDUCE_METRIC_ERR_SQ_INT: u32 = 1u;
const REDUCE_METRIC_ERR_MAX: u32 = 2u;
const REDUCE_METRIC_EFFORT: u32 = 3u;
const REDUCE_METRIC_SAT_TIME: u32 = 4u;
const REDUCE_METRIC_SETTLE_TIME: u32 = 5u;

/// What one reduction dispatch reads besides the buffers (one per slab).
struct ReduceUniforms {
    /// Drones of the slab: the stride of the structure-of-arrays buffers.
    drones: u32,
    /// Gain sets of the slab (its drones / `reps`).
    sets: u32,
    /// Drones per gain set (at most `REDUCE_MAX_REPS`).
    reps: u32,
    /// Elements of `model_buf` (1: shared, else one per drone; read as `i % model_len`).
    model_len: u32,
    /// `f32` words per model; the mass is word 0.
    model_stride: u32,
    /// State component of the first position coordinate.
    pos_component: u32,
    /// Position coordinates (3: quadrotor, 2: planar drone).
    dims: u32,
    /// Rotors: `Σ T_i²` at hover is `(m g)² / rotors`.
    rotors: f32,
    /// The target every drone's final error is measured from (m).
    target_x: f32,
    target_y: f32,
    target_z: f32,
    /// Standard gravity (m/s²).
    gravity: f32,
    /// Invocations per gain set: the power of two ≥ `reps`, ≤ `REDUCE_WORKGROUP_SIZE`.
    segment: u32,
    _pad1: u32,
    _pad2: u32,
    _pad3: u32,
}

@group(0) @binding(0) var<uniform> params: ReduceUniforms;
@group(0) @binding(1) var<storage, read> model_buf: array<f32>;
@group(0) @binding(2) var<storage, read> state_buf: array<f32>;
@group(0) @binding(3) var<storage, read> metrics_buf: array<f32>;
@group(0) @binding(4) var<storage, read> status_buf: array<u32>;
@group(0) @binding(5) var<storage, read_write> out_buf: array<f32>;

/// Sort keys of one metric, one per invocation ([`order_key`]).
var<workgroup> keys: array<u32, REDUCE_WORKGROUP_SIZE>;
/// Partial sums of the sorted survivors' values (the mean's tree).
var<workgroup> sums: array<f32, REDUCE_WORKGROUP_SIZE>;
/// Crashed + (diverged << 16) per invocation, then per segment (tree).
var<workgroup> tally: array<u32, REDUCE_WORKGROUP_SIZE>;

/// `x / t`, or 0 when the drone never flew (`t ≤ 0`), as the host's `per_t`.
fn per_time(x: f32, t: f32) -> f32 {
    return select(0.0, x / t, t > 0.0);
}

/// Metric `metric` (index into `Metric::ALL`) of slab drone `i`.
fn drone_value(metric: u32, i: u32) -> f32 {
    let n = params.drones;
    let t = metrics_buf[REDUCE_METRIC_ACTIVE_TIME * n + i];
    switch metric {
        case 0u: {
            return sqrt(per_time(metrics_buf[REDUCE_METRIC_ERR_SQ_INT * n + i], t));
        }
        case 1u: {
            return metrics_buf[REDUCE_METRIC_ERR_SQ_INT * n + i];
        }
        case 2u: {
            return metrics_buf[REDUCE_METRIC_ERR_MAX * n + i];
        }
        case 3u: {
            // Written out per coordinate (no local array: lavapipe miscompiled one here).
            let c = params.pos_component;
            let dx = state_buf[c * n + i] - params.target_x;
            let dy = state_buf[(c + 1u) * n + i] - params.target_y;
            var sq = dx * dx + dy * dy;
            if params.dims > 2u {
                let dz = state_buf[(c + 2u) * n + i] - params.target_z;
                sq += dz * dz;
            }
            return sqrt(sq);
        }
        case 4u: {
            return metrics_buf[REDUCE_METRIC_SETTLE_TIME * n + i];
        }
        case 5u: {
            let mg = model_buf[(i % params.model_len) * params.model_stride] * params.gravity;
            return per_time(metrics_buf[REDUCE_METRIC_EFFORT * n + i], t) / (mg * mg / params.rotors);
        }
        default: {
            return per_time(metrics_buf[REDUCE_METRIC_SAT_TIME * n + i], t);
        }
    }
}

/// An integer key whose unsigned order is the total order of `f64::total_cmp` on `v`
/// (−NaN < −∞ < … < −0 < +0 < … < +∞ < +NaN), as the host sorts.
fn order_key(v: f32) -> u32 {
    let b = bitcast<u32>(v);
    return select(b | 0x80000000u, ~b, (b & 0x80000000u) != 0u);
}

/// Inverse of [`order_key`].
fn key_value(k: u32) -> f32 {
    return bitcast<f32>(select(~k, k & 0x7fffffffu, (k & 0x80000000u) != 0u));
}

/// Sorts every aligned block of `params.segment` keys ascending (a bitonic network whose
/// first comparison of each merge is the mirror, so all blocks sort the same way). Call
/// from uniform control flow: every invocation passes every barrier.
fn sort_segments(lid: u32) {
    let seg = params.segment;
    for (var k = 2u; k <= seg; k <<= 1u) {
        for (var j = k >> 1u; j > 0u; j >>= 1u) {
            let partner = select(lid ^ j, lid ^ (k - 1u), j == (k >> 1u));
            if partner > lid {
                let a = keys[lid];
                let b = keys[partner];
                if a > b {
                    keys[lid] = b;
                    keys[partner] = a;
                }
            }
            workgroupBarrier();
        }
    }
}

/// Sums `sums` over every aligned block of `params.segment` into its first entry (a tree).
fn sum_segments(lane: u32, lid: u32) {
    for (var half = params.segment >> 1u; half > 0u; half >>= 1u) {
        if lane < half {
            sums[lid] += sums[lid + half];
        }
        workgroupBarrier();
    }
}

/// Adds `tally` over every aligned block of `params.segment` into its first entry.
fn tally_segments(lane: u32, lid: u32) {
    for (var half = params.segment >> 1u; half > 0u; half >>= 1u) {
        if lane < half {
            tally[lid] += tally[lid + half];
        }
        workgroupBarrier();
    }
}

/// Reduces `REDUCE_WORKGROUP_SIZE / params.segment` gain sets per workgroup, one
/// invocation per drone. The dispatch may be two-dimensional, as the step's. No early
/// return: every invocation reaches every barrier.
@compute @workgroup_size(REDUCE_WORKGROUP_SIZE)
fn reduce_sets(
    @builtin(workgroup_id) wid: vec3<u32>,
    @builtin(num_workgroups) nwg: vec3<u32>,
    @builtin(local_invocation_index) lid: u32,
) {
    let seg = params.segment;
    let lane = lid % seg;
    let base = lid - lane;
    let s = (wid.y * nwg.x + wid.x) * (REDUCE_WORKGROUP_SIZE / seg) + lid / seg;
    let set_live = s < params.sets;
    let live = set_live && lane < params.reps;
    let drone = s * params.reps + lane;
    var code = 0u;
    if live {
        code = status_buf[drone];
    }
    let crashed = code == REDUCE_STATUS_CRASHED;
    let diverged = code == REDUCE_STATUS_DIVERGED;
    let survivor = live && !crashed && !diverged;
    tally[lid] = select(0u, 1u, live && crashed) + select(0u, 1u << 16u, live && diverged);
    workgroupBarrier();
    tally_segments(lane, lid);
    let counts = tally[base];
    let failed = (counts & 0xffffu) + (counts >> 16u);
    let k = params.reps - min(failed, params.reps);
    let out = s * REDUCE_OUT_WORDS;
    if set_live && lane == 0u {
        out_buf[out] = f32(counts & 0xffffu);
        out_buf[out + 1u] = f32(counts >> 16u);
    }
    for (var m = 0u; m < REDUCE_METRICS; m++) {
        var v = 0.0;
        if survivor {
            v = drone_value(m, drone);
        }
        keys[lid] = select(REDUCE_KEY_FAILED, order_key(v), survivor);
        workgroupBarrier();
        sort_segments(lid);
        let value = key_value(keys[lid]);
        sums[lid] = select(0.0, value, lane < k);
        let o = out + 2u + 4u * m;
        if set_live && k > 0u {
            // Nearest rank: sorted[ceil(q k) − 1], ceil(k / 2) and ceil(9 k / 10) exactly.
            if lane == (k + 1u) / 2u - 1u {
                out_buf[o + 1u] = value;
            }
            if lane == max((9u * k + 9u) / 10u, 1u) - 1u {
                out_buf[o + 2u] = value;
            }
            if lane == k - 1u {
                out_buf[o + 3u] = value;
            }
        }
        workgroupBarrier();
        sum_segments(lane, lid);
        if set_live && lane == 0u {
            if k == 0u {
                // Every drone failed: the host writes NaNs (it knows from the counts).
                out_buf[o] = 0.0;
                out_buf[o + 1u] = 0.0;
                out_buf[o + 2u] = 0.0;
                out_buf[o + 3u] = 0.0;
            } else {
                out_buf[o] = sums[base] / f32(k);
            }
        }
        workgroupBarrier();
    }
}
