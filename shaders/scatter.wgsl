// requires: (none)
//
// The sparse row upload of a slab: a program of its own (not concatenated with the
// step's files). The host packs one entry per edited drone, `SCATTER_HEADER_WORDS +
// state_components + metric_components + 1` `u32` words each: the drone's index in the
// slab, the edit (0: the whole row, 1: hold), then for a whole row its state components
// and metrics (the bit patterns of their `f32`s, component order) and its status. One
// invocation per entry writes that drone's row of the SoA buffers (`[c * drones + i]`),
// or holds it (status running → done, a failed status kept). Each drone appears at most
// once. Layout: `src/gpu/passes.rs` (`ScatterUniforms`, `SCATTER_BINDINGS`).

/// Invocations per workgroup (`passes::SCATTER_WORKGROUP_SIZE`).
const SCATTER_WORKGROUP_SIZE: u32 = 64u;
/// Words before an entry's payload: drone index, edit.
const SCATTER_HEADER_WORDS: u32 = 2u;
/// The step's status codes (`step.wgsl`).
const SCATTER_STATUS_RUNNING: u32 = 0u;
const SCATTER_STATUS_DONE: u32 = 3u;
/// The hold edit.
const SCATTER_EDIT_HOLD: u32 = 1u;

struct ScatterUniforms {
    entries: u32,
    drones: u32,
    state_components: u32,
    metric_components: u32,
    /// Workgroups in x of the dispatch grid.
    width: u32,
    _pad0: u32,
    _pad1: u32,
    _pad2: u32,
}

@group(0) @binding(0) var<uniform> params: ScatterUniforms;
@group(0) @binding(1) var<storage, read> rows_buf: array<u32>;
@group(0) @binding(2) var<storage, read_write> state_buf: array<f32>;
@group(0) @binding(3) var<storage, read_write> metrics_buf: array<f32>;
@group(0) @binding(4) var<storage, read_write> status_buf: array<u32>;

@compute @workgroup_size(SCATTER_WORKGROUP_SIZE)
fn scatter_rows(@builtin(global_invocation_id) gid: vec3<u32>) {
    let k = gid.x + gid.y * params.width * SCATTER_WORKGROUP_SIZE;
    if k >= params.entries {
        return;
    }
    let s = params.state_components;
    let m = params.metric_components;
    let base = k * (SCATTER_HEADER_WORDS + s + m + 1u);
    let i = rows_buf[base];
    let n = params.drones;
    if rows_buf[base + 1u] == SCATTER_EDIT_HOLD {
        if status_buf[i] == SCATTER_STATUS_RUNNING {
            status_buf[i] = SCATTER_STATUS_DONE;
        }
        return;
    }
    let payload = base + SCATTER_HEADER_WORDS;
    for (var c = 0u; c < s; c++) {
        state_buf[c * n + i] = bitcast<f32>(rows_buf[payload + c]);
    }
    for (var c = 0u; c < m; c++) {
        metrics_buf[c * n + i] = bitcast<f32>(rows_buf[payload + s + c]);
    }
    status_buf[i] = rows_buf[payload + s + m];
}
