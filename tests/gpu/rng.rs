//! The WGSL generator (`shaders/rng.wgsl`) against `src/rng.rs`, bit for bit: a small
//! compute shader (rng.wgsl + a test entry point) evaluates every function on 65 536
//! keys (an edge-value grid: seeds with high bits set, drones, steps and streams near 0,
//! 2³¹ and `u32::MAX`; then pseudo-random keys), and the results are compared with the
//! Rust functions: hashes and `rng_uniform` / `normal_fast` bits exactly,
//! `rng_uniform_range` to rounding. The test shader is validated with naga first (no
//! adapter needed); the GPU part skips without an adapter (see `gpu/mod.rs`).

use quadbatch::gpu::wgpu::{self, naga};
use quadbatch::rng;

const KEYS: usize = 65_536;
/// `u32` outputs per key (the order of `out[o + …]` in [`ENTRY`]).
const OUTPUTS: usize = 7;
/// Workgroup size of the test entry point.
const WORKGROUP: usize = 64;
/// The interval of the `rng_uniform_range` check.
const RANGE: (f32, f32) = (-2.5, 4.0);

/// The test entry point appended to rng.wgsl: one key per invocation, `OUTPUTS` words out.
const ENTRY: &str = r#"
struct RngKey { seed_lo: u32, seed_hi: u32, drone: u32, step: u32, stream: u32 }

@group(0) @binding(0) var<storage, read> keys: array<RngKey>;
@group(0) @binding(1) var<storage, read_write> out: array<u32>;

const RANGE_LO: f32 = -2.5;
const RANGE_HI: f32 = 4.0;

@compute @workgroup_size(64)
fn rng_test(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = gid.x;
    if i >= arrayLength(&keys) {
        return;
    }
    let k = keys[i];
    let key = drone_key(k.seed_lo, k.seed_hi, k.drone);
    let o = i * 7u;
    out[o] = hash_key(k.seed_lo, k.seed_hi, k.drone, k.step, k.stream);
    out[o + 1u] = bitcast<u32>(rng_uniform(k.seed_lo, k.seed_hi, k.drone, k.step, k.stream));
    out[o + 2u] = bitcast<u32>(normal_fast(k.seed_lo, k.seed_hi, k.drone, k.step, k.stream));
    out[o + 3u] = key;
    out[o + 4u] = hash_step(key, k.step, k.stream);
    out[o + 5u] = bitcast<u32>(normal_fast_keyed(key, k.step, k.stream));
    out[o + 6u] = bitcast<u32>(rng_uniform_range(k.seed_lo, k.seed_hi, k.drone, k.step, k.stream, RANGE_LO, RANGE_HI));
}
"#;

/// rng.wgsl (as compiled into the library) followed by the test entry point.
fn test_program() -> String {
    let (_, rng_wgsl) = quadbatch::gpu::shader::SLAB_SOURCES
        .iter()
        .find(|(n, _)| *n == "rng.wgsl")
        .expect("rng.wgsl is one of the shared files, gpu::shader::SLAB_SOURCES");
    format!("{rng_wgsl}\n{ENTRY}")
}

/// A key: `(seed, drone, step, stream)`.
type Key = (u64, u32, u32, u32);

/// SplitMix64, the test's own source of pseudo-random keys (independent of `rng`).
fn splitmix(state: &mut u64) -> u64 {
    *state = state.wrapping_add(0x9e37_79b9_7f4a_7c15);
    let mut z = *state;
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// `KEYS` keys: the grid of edge values, then pseudo-random keys whose fields are small,
/// near `u32::MAX` or anything, a third of the time each.
fn keys() -> Vec<Key> {
    let seeds = [0u64, 1, 7, 0xffff_ffff, 1 << 32, 0x8000_0000_0000_0000, 0xdead_beef_cafe_f00d, u64::MAX];
    let counters = [0u32, 1, 2, 1023, 0x7fff_ffff, 0x8000_0000, u32::MAX - 1, u32::MAX];
    let mut keys = Vec::with_capacity(KEYS);
    for &seed in &seeds {
        for &d in &counters {
            for &s in &counters {
                for &k in &counters {
                    keys.push((seed, d, s, k));
                }
            }
        }
    }
    let mut state = 0x5eed_u64;
    let field = |state: &mut u64| {
        let r = splitmix(state);
        let v = (r >> 32) as u32;
        match r % 3 {
            0 => v % 4096,
            1 => u32::MAX - v % 4096,
            _ => v,
        }
    };
    while keys.len() < KEYS {
        let seed = match splitmix(&mut state) % 3 {
            0 => splitmix(&mut state) % 4096,
            1 => u64::MAX - splitmix(&mut state) % 4096,
            _ => splitmix(&mut state),
        };
        let (d, s, k) = (field(&mut state), field(&mut state), field(&mut state));
        keys.push((seed, d, s, k));
    }
    keys
}

/// The expected outputs of one key, in the shader's order.
fn expected((seed, d, s, k): Key) -> [u32; OUTPUTS] {
    let key = rng::drone_key(seed, d);
    [
        rng::hash_key(seed, d, s, k),
        rng::uniform(seed, d, s, k).to_bits(),
        rng::normal_fast(seed, d, s, k).to_bits(),
        key,
        rng::hash_step(key, s, k),
        rng::normal_fast_keyed(key, s, k).to_bits(),
        rng::uniform_range(seed, d, s, k, RANGE.0, RANGE.1).to_bits(),
    ]
}

const NAMES: [&str; OUTPUTS] =
    ["hash_key", "rng_uniform", "normal_fast", "drone_key", "hash_step", "normal_fast_keyed", "rng_uniform_range"];

/// The test program is valid WGSL (naga), so a failure below is the GPU's, not the test's.
#[test]
fn rng_test_program_validates() {
    let source = test_program();
    let module = naga::front::wgsl::parse_str(&source)
        .unwrap_or_else(|e| panic!("the rng test program does not parse:\n{}", e.emit_to_string(&source)));
    naga::valid::Validator::new(naga::valid::ValidationFlags::all(), naga::valid::Capabilities::default())
        .validate(&module)
        .unwrap_or_else(|e| panic!("the rng test program does not validate: {e:?}"));
    let ep = module.entry_points.iter().find(|e| e.name == "rng_test").expect("entry point");
    assert_eq!(ep.workgroup_size, [WORKGROUP as u32, 1, 1]);
}

/// Runs the test program on `keys` and returns `OUTPUTS` words per key.
fn run_on_gpu(context: &quadbatch::gpu::GpuContext, keys: &[Key]) -> Vec<u32> {
    let (device, queue) = (context.device(), context.queue());
    let scope = device.push_error_scope(wgpu::ErrorFilter::Validation);
    let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
        label: Some("rng test"),
        source: wgpu::ShaderSource::Wgsl(test_program().into()),
    });
    let pipeline = device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
        label: Some("rng test"),
        layout: None,
        module: &module,
        entry_point: Some("rng_test"),
        compilation_options: Default::default(),
        cache: None,
    });
    let words: Vec<u32> =
        keys.iter().flat_map(|&(seed, d, s, k)| [seed as u32, (seed >> 32) as u32, d, s, k]).collect();
    let input_bytes: Vec<u8> = words.iter().flat_map(|w| w.to_le_bytes()).collect();
    let out_bytes = (keys.len() * OUTPUTS * 4) as u64;
    let input = device.create_buffer(&wgpu::BufferDescriptor {
        label: Some("rng test keys"),
        size: input_bytes.len() as u64,
        usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_DST,
        mapped_at_creation: false,
    });
    let output = device.create_buffer(&wgpu::BufferDescriptor {
        label: Some("rng test out"),
        size: out_bytes,
        usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_SRC,
        mapped_at_creation: false,
    });
    let staging = device.create_buffer(&wgpu::BufferDescriptor {
        label: Some("rng test readback"),
        size: out_bytes,
        usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
        mapped_at_creation: false,
    });
    queue.write_buffer(&input, 0, &input_bytes);
    let bind_group = device.create_bind_group(&wgpu::BindGroupDescriptor {
        label: Some("rng test"),
        layout: &pipeline.get_bind_group_layout(0),
        entries: &[
            wgpu::BindGroupEntry { binding: 0, resource: input.as_entire_binding() },
            wgpu::BindGroupEntry { binding: 1, resource: output.as_entire_binding() },
        ],
    });
    let mut encoder = device.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("rng test") });
    {
        let mut pass = encoder
            .begin_compute_pass(&wgpu::ComputePassDescriptor { label: Some("rng test"), timestamp_writes: None });
        pass.set_pipeline(&pipeline);
        pass.set_bind_group(0, &bind_group, &[]);
        pass.dispatch_workgroups(keys.len().div_ceil(WORKGROUP) as u32, 1, 1);
    }
    encoder.copy_buffer_to_buffer(&output, 0, &staging, 0, out_bytes);
    queue.submit([encoder.finish()]);
    if let Some(e) = pollster::block_on(scope.pop()) {
        panic!("the rng test program failed on `{}`: {e}", context.adapter_name());
    }

    let (tx, rx) = std::sync::mpsc::channel();
    staging.slice(..).map_async(wgpu::MapMode::Read, move |r| {
        let _ = tx.send(r);
    });
    // Another test thread sharing the device may be the one whose poll runs the callback.
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(120);
    let mapped = loop {
        device.poll(wgpu::PollType::wait_indefinitely()).expect("waiting for the device");
        match rx.recv_timeout(std::time::Duration::from_millis(50)) {
            Ok(r) => break r,
            Err(_) if std::time::Instant::now() < deadline => continue,
            Err(e) => panic!("the rng readback was never mapped: {e}"),
        }
    };
    mapped.expect("mapping the rng readback");
    let out: Vec<u32> = {
        let view = staging.slice(..).get_mapped_range().expect("mapped range");
        view.chunks_exact(4).map(|b| u32::from_le_bytes([b[0], b[1], b[2], b[3]])).collect()
    };
    staging.unmap();
    out
}

#[test]
fn wgsl_rng_matches_rust_bit_for_bit() {
    let Some(context) = super::context() else { return };
    let keys = keys();
    assert_eq!(keys.len(), KEYS);
    let gpu = run_on_gpu(&context, &keys);
    assert_eq!(gpu.len(), KEYS * OUTPUTS);
    let mut mismatches = [0usize; OUTPUTS];
    let mut first = Vec::new();
    for (i, &key) in keys.iter().enumerate() {
        let want = expected(key);
        let got = &gpu[i * OUTPUTS..(i + 1) * OUTPUTS];
        for j in 0..OUTPUTS {
            let bad = if j == 6 {
                // lo + (hi − lo)·u may be fused on the GPU: one rounding of |x| ≤ 4 apart.
                (f32::from_bits(got[j]) - f32::from_bits(want[j])).abs() > 4.0 * f32::EPSILON
            } else {
                got[j] != want[j]
            };
            if bad {
                mismatches[j] += 1;
                if first.len() < 10 {
                    first.push(format!(
                        "key {key:x?}: {} GPU {:#010x} ({}) CPU {:#010x} ({})",
                        NAMES[j],
                        got[j],
                        f32::from_bits(got[j]),
                        want[j],
                        f32::from_bits(want[j])
                    ));
                }
            }
        }
    }
    let summary: Vec<String> = NAMES.iter().zip(mismatches).map(|(n, m)| format!("{n}: {m}")).collect();
    assert!(
        mismatches.iter().all(|&m| m == 0),
        "WGSL rng differs from src/rng.rs on `{}` ({} keys; mismatches {}):\n{}",
        context.adapter_name(),
        KEYS,
        summary.join(", "),
        first.join("\n")
    );
    println!("rng parity: {KEYS} keys, 7 outputs each, bit-identical on `{}`", context.adapter_name());
}
