//! CPU-only: every WGSL file parses and validates with naga, the program builds for every
//! integrator and controller, and the host ↔ WGSL layouts and shared constants agree
//! with the Rust definitions. No adapter needed.

use super::wgsl::{
    all_sources, assert_bindings, assert_builds_for_every_pipeline, assert_slab_constants_match,
    assert_step_uniforms_match, assert_struct_matches, constant, constant_u32, parse, rust_layout, shader_dir,
    validate,
};
use quadbatch::batch::ControllerKind;
use quadbatch::control::lqr::LqrGain;
use quadbatch::control::{Gains, Reference};
use quadbatch::gpu::layout::{self, BindingKind, BINDINGS};
use quadbatch::gpu::shader::{requires, SLAB_SOURCES};
use quadbatch::gpu::wgpu::naga;
use quadbatch::gpu::GpuVehicle;
use quadbatch::model::DroneModel;
use quadbatch::trajectory::{TrajHeader, TrajSegment, TRAJ_COEFFS};
use std::collections::BTreeSet;
use std::mem::size_of;

/// The quadrotor's whole program.
const PROGRAM: &str = <quadbatch::Quadrotor as GpuVehicle>::PROGRAM.source;

/// The file and, recursively, everything it requires, in [`all_sources`] order.
fn with_requirements(sources: &[(&str, &str)], name: &str) -> String {
    let mut needed = BTreeSet::new();
    let mut todo = vec![name.to_string()];
    while let Some(f) = todo.pop() {
        if needed.insert(f.clone()) {
            let (_, src) =
                sources.iter().find(|(n, _)| *n == f).unwrap_or_else(|| panic!("`{f}` is required but in no program"));
            todo.extend(requires(src).into_iter().map(String::from));
        }
    }
    sources.iter().filter(|(n, _)| needed.contains(*n)).map(|(_, s)| *s).collect::<Vec<_>>().join("\n")
}

#[test]
fn every_shader_file_parses_and_validates_with_its_requirements() {
    let on_disk: BTreeSet<String> = std::fs::read_dir(shader_dir())
        .expect("shaders/ exists")
        .filter_map(|e| e.ok())
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".wgsl"))
        .collect();
    assert!(!on_disk.is_empty(), "no .wgsl files found in shaders/");
    let sources = all_sources();
    let compiled: BTreeSet<String> = sources.iter().map(|(n, _)| n.to_string()).collect();
    assert_eq!(
        on_disk, compiled,
        "every file in shaders/ must be part of a program (a vehicle's, an env pass, the scatter or the reduction)"
    );
    for (name, source) in &sources {
        let disk = std::fs::read_to_string(shader_dir().join(name)).expect("read");
        assert_eq!(&disk, source, "{name}: stale copy compiled into the library");
        assert!(source.starts_with("// requires:"), "{name}: first line must say `// requires: …`");
        let unit = with_requirements(&sources, name);
        let module = parse(name, &unit);
        validate(name, &module);
    }
}

/// Each vehicle's program is the shared files, then its own (each file once, with every
/// file it requires), and its source is exactly its files concatenated.
#[test]
fn vehicle_programs_are_the_shared_files_then_their_own() {
    let programs = [<quadbatch::Quadrotor as GpuVehicle>::PROGRAM, <quadbatch::Planar as GpuVehicle>::PROGRAM];
    let mut own_files = BTreeSet::new();
    for program in programs {
        let names: Vec<&str> = program.sources.iter().map(|s| s.0).collect();
        let shared: Vec<&str> = SLAB_SOURCES.iter().map(|s| s.0).collect();
        assert_eq!(&names[..shared.len()], &shared[..], "{}", program.name);
        assert_eq!(names.iter().collect::<BTreeSet<_>>().len(), names.len(), "{}: a file twice", program.name);
        // Whatever a file requires is in the program (WGSL declarations may come in any
        // order: `flatness.wgsl` and `cascaded.wgsl` require each other).
        for (name, src) in program.sources {
            for r in requires(src) {
                assert!(names.contains(&r), "{}: {name} requires {r}, which is not in it", program.name);
            }
        }
        for name in &names[shared.len()..] {
            assert!(own_files.insert(*name), "{name} is in two vehicles' own files");
        }
        let joined: String = program.sources.iter().map(|(_, s)| format!("{s}\n")).collect();
        assert!(program.source == joined, "{}: the source is not its files concatenated", program.name);
        assert!(program.source.contains(&format!("fn {}(", program.entry_point)), "{}", program.name);
    }
}

/// The program specialized for every integrator and controller validates and translates
/// to SPIR-V (what the Vulkan backend does with it).
#[test]
fn program_builds_for_every_integrator_and_controller() {
    let module = parse("the program", PROGRAM);
    let info = validate("the program", &module);
    let controllers: Vec<ControllerKind> = layout::CONTROLLER_CONSTANTS.iter().map(|&(_, k)| k).collect();
    assert_builds_for_every_pipeline(&module, &info, layout::ENTRY_POINT, &controllers);
}

#[test]
fn shared_constants_match_rust() {
    let module = parse("the program", PROGRAM);
    assert_slab_constants_match(&module, layout::ENTRY_POINT);
    assert_eq!(constant_u32(&module, "STATE_COMPONENTS"), layout::STATE_COMPONENTS);
    assert_eq!(constant_u32(&module, "DRONE_MODEL_FLOATS") as usize, layout::DRONE_MODEL_FLOATS);
    for (name, integrator) in layout::INTEGRATOR_CONSTANTS {
        assert_eq!(constant_u32(&module, name), layout::integrator_code(integrator), "{name}");
    }
    for (name, controller) in layout::CONTROLLER_CONSTANTS {
        assert_eq!(Some(constant_u32(&module, name)), layout::controller_code(controller), "{name}");
    }
    assert_eq!(layout::controller_code(ControllerKind::Cascaded), Some(0));
    // Every controller kind has a WGSL constant and its own code: none falls back.
    for kind in [ControllerKind::Cascaded, ControllerKind::Lqr, ControllerKind::Direct] {
        let named = layout::CONTROLLER_CONSTANTS.iter().filter(|(_, k)| *k == kind).count();
        assert_eq!(named, 1, "{kind:?} must be named by exactly one CONTROLLER_* constant");
        assert!(layout::controller_code(kind).is_some(), "{kind:?} has no GPU code");
    }
    let codes: BTreeSet<Option<u32>> =
        layout::CONTROLLER_CONSTANTS.iter().map(|&(_, k)| layout::controller_code(k)).collect();
    assert_eq!(codes.len(), layout::CONTROLLER_CONSTANTS.len(), "controller codes must be distinct");
    assert_eq!(constant_u32(&module, "CONTROLLER_LQR"), 2);
    for (name, index) in layout::STATE_FIELD_CONSTANTS {
        assert_eq!(constant_u32(&module, name), index, "{name}");
    }
    // The state index map follows the field order of QuadState, component by component.
    let mut order = Vec::new();
    layout::STATE_INDEX.map(|&c| order.push(c));
    assert_eq!(order, (0..layout::STATE_COMPONENTS).collect::<Vec<_>>());
    let mut order = Vec::new();
    layout::METRIC_INDEX.map(|&c| order.push(c));
    assert_eq!(order, (0..layout::METRIC_COMPONENTS).collect::<Vec<_>>());
    for (name, stream) in layout::STREAM_CONSTANTS {
        assert_eq!(constant_u32(&module, name), stream, "{name}");
    }
    assert_eq!(constant_u32(&module, "TRAJ_COEFFS") as usize, TRAJ_COEFFS);
    assert_eq!(constant_u32(&module, "TRAJ_HEADER_WORDS") as usize, layout::TRAJ_HEADER_WORDS);
    assert_eq!(constant_u32(&module, "TRAJ_SEGMENT_WORDS") as usize, layout::TRAJ_SEGMENT_WORDS);
    assert_eq!(layout::TRAJ_HEADER_WORDS * 4, size_of::<TrajHeader>());
    assert_eq!(layout::TRAJ_SEGMENT_WORDS * 4, size_of::<TrajSegment>());
    match constant(&module, "GRAVITY") {
        naga::Literal::F32(g) => assert_eq!(g, quadbatch::model::GRAVITY as f32),
        other => panic!("GRAVITY: {other:?}"),
    }
}

/// The generator's constants (`shaders/rng.wgsl` ↔ `src/rng.rs`), bit for bit. (The
/// functions themselves are compared on a GPU by `gpu::rng`.)
#[test]
fn rng_constants_match_rust() {
    let module = parse("the program", PROGRAM);
    assert_eq!(constant_u32(&module, "RNG_SEED_OFFSET"), quadbatch::rng::RNG_SEED_OFFSET);
    assert_eq!(constant_u32(&module, "RNG_STEP_MUL"), quadbatch::rng::RNG_STEP_MUL);
    assert_eq!(constant_u32(&module, "RNG_STREAM_MUL"), quadbatch::rng::RNG_STREAM_MUL);
    match constant(&module, "NORMAL_FAST_SCALE") {
        naga::Literal::F32(s) => assert_eq!(s.to_bits(), quadbatch::rng::NORMAL_FAST_SCALE.to_bits()),
        other => panic!("NORMAL_FAST_SCALE: {other:?}"),
    }
    match constant(&module, "NORMAL_FAST_CENTRE") {
        naga::Literal::I32(c) => assert_eq!(c, quadbatch::rng::NORMAL_FAST_CENTRE),
        other => panic!("NORMAL_FAST_CENTRE: {other:?}"),
    }
}

#[test]
fn host_structs_have_the_same_layout_in_wgsl_and_rust() {
    let module = parse("the program", PROGRAM);
    assert_struct_matches(&module, "DroneModel", (size_of::<DroneModel<f32>>(), DroneModel::<f32>::FIELDS.to_vec()));
    assert_struct_matches(&module, "Gains", (size_of::<Gains<f32>>(), Gains::<f32>::FIELDS.to_vec()));
    assert_struct_matches(&module, "Reference", (size_of::<Reference<f32>>(), Reference::<f32>::FIELDS.to_vec()));
    assert_eq!(size_of::<Reference<f32>>(), layout::REFERENCE_FLOATS * 4);
    // The trajectory tables are bound as `u32` words, but their WGSL structs (what
    // `traj_header` / `traj_segment` assemble) have the Rust layout word for word.
    assert_struct_matches(
        &module,
        "TrajSegment",
        rust_layout!(TrajSegment {
            t_start: f32,
            t_end: f32,
            inv_duration: f32,
            pad: f32,
            coeffs: [[f32; TRAJ_COEFFS]; 4]
        }),
    );
    assert_struct_matches(
        &module,
        "TrajHeader",
        rust_layout!(TrajHeader { first: u32, count: u32, has_yaw: u32, pad: u32 }),
    );
    assert_struct_matches(&module, "LqrGain", (size_of::<LqrGain<f32>>(), LqrGain::<f32>::FIELDS.to_vec()));
    assert_eq!(size_of::<LqrGain<f32>>(), layout::LQR_GAIN_FLOATS * 4);
    // Row-major `k[input][state]`: the inner array's stride is one f32, the outer one row.
    let ty = module.types.iter().find(|(_, t)| t.name.as_deref() == Some("LqrGain")).expect("LqrGain").1;
    let naga::TypeInner::Struct { members, .. } = &ty.inner else { panic!("LqrGain is not a struct") };
    let naga::TypeInner::Array { base: row, size: naga::ArraySize::Constant(rows), stride: row_stride } =
        module.types[members[0].ty].inner
    else {
        panic!("LqrGain.k is not a fixed-size array")
    };
    let naga::TypeInner::Array { size: naga::ArraySize::Constant(cols), stride: col_stride, .. } =
        module.types[row].inner
    else {
        panic!("LqrGain.k[i] is not a fixed-size array")
    };
    assert_eq!((rows.get(), cols.get()), (4, 12), "LqrGain.k is 4 inputs × 12 states");
    assert_eq!((row_stride, col_stride), (48, 4), "LqrGain.k strides");
    assert_step_uniforms_match(&module);
}

/// The bindings the shader declares are the ones the host binds (`layout::BINDINGS`),
/// with the element types the host writes, and `shaders/README.md` lists each of them.
#[test]
fn bindings_match_the_host_and_the_readme() {
    let module = parse("the program", PROGRAM);
    assert_bindings(&module, &BINDINGS, "0");
    let element = |name: &str| -> (String, u32) {
        let (_, g) = module.global_variables.iter().find(|(_, g)| g.name.as_deref() == Some(name)).expect("global");
        match &module.types[g.ty].inner {
            naga::TypeInner::Array { base, size: naga::ArraySize::Dynamic, stride } => (
                module.types[*base].name.clone().unwrap_or_else(|| format!("{:?}", module.types[*base].inner)),
                *stride,
            ),
            _ => (module.types[g.ty].name.clone().unwrap_or_default(), 0),
        }
    };
    // Element strides equal the Rust sizes the host copies.
    assert_eq!(element("model_buf"), ("DroneModel".into(), size_of::<DroneModel<f32>>() as u32));
    assert_eq!(element("gains_buf"), ("Gains".into(), size_of::<Gains<f32>>() as u32));
    assert_eq!(element("ref_buf"), ("Reference".into(), size_of::<Reference<f32>>() as u32));
    assert_eq!(element("lqr_buf"), ("LqrGain".into(), size_of::<LqrGain<f32>>() as u32));
    assert_eq!(element("state_buf").1, 4);
    assert_eq!(element("metrics_buf").1, 4);
    assert_eq!(element("status_buf").1, 4);
    assert_eq!(element("traj_buf").1, 4, "traj_buf is bound as u32 words");
}

/// `slab.wgsl`, with only what it requires, declares the uniforms and the bindings both
/// programs share (`layout::SLAB_BINDINGS`) with their Rust layout, and the constants it
/// shares with Rust; both programs' tables are those bindings and their own constant
/// arrays, and the slab bindings are where the host binds its buffers.
#[test]
fn the_shared_slab_file_matches_rust() {
    let unit = with_requirements(&all_sources(), "slab.wgsl");
    let module = parse("slab.wgsl", &unit);
    validate("slab.wgsl", &module);
    assert_step_uniforms_match(&module);
    let bound: Vec<(u32, String)> = module
        .global_variables
        .iter()
        .filter_map(|(_, g)| Some((g.binding.as_ref()?.binding, g.name.clone()?)))
        .collect();
    let slab: Vec<(u32, String)> = layout::SLAB_BINDINGS.iter().map(|b| (b.0, b.1.to_string())).collect();
    assert_eq!(bound, slab, "slab.wgsl declares exactly layout::SLAB_BINDINGS");
    assert_eq!(constant_u32(&module, "WORKGROUP_SIZE"), layout::WORKGROUP_SIZE);
    for (name, index) in layout::METRIC_CONSTANTS {
        assert_eq!(constant_u32(&module, name), index, "{name}");
    }
    assert_eq!(
        layout::SLAB_BINDINGS.map(|b| b.0),
        [
            layout::PARAMS_BINDING,
            layout::STATE_BINDING,
            layout::METRICS_BINDING,
            layout::STATUS_BINDING,
            layout::TRAJ_BINDING
        ]
    );
    for (table, own) in [
        (&BINDINGS[..], &layout::CONSTANT_BINDINGS[..]),
        (&quadbatch::planar::layout::PLANAR_BINDINGS[..], &quadbatch::planar::layout::PLANAR_CONSTANT_BINDINGS[..]),
    ] {
        let mut want: Vec<_> = layout::SLAB_BINDINGS.iter().chain(own).copied().collect();
        want.sort_by_key(|b| b.0);
        assert_eq!(table, &want[..], "a program's bindings are the slab's and its constant arrays'");
    }
    assert!(layout::CONSTANT_BINDINGS.iter().all(|b| b.2 == BindingKind::StorageRead));
}

/// The reduction program (`reduce.wgsl`, compiled on its own) builds to SPIR-V, and its
/// constants, uniform struct and bindings are the host's; its copies of the step's
/// status codes and metric components agree with the step's.
#[test]
fn reduce_program_matches_the_host() {
    use quadbatch::gpu::layout::{ReduceUniforms, REDUCE_BINDINGS};
    use quadbatch::gpu::shader::REDUCE_PROGRAM;
    let module = parse("reduce.wgsl", REDUCE_PROGRAM);
    let info = validate("reduce.wgsl", &module);
    let ep = module.entry_points.iter().find(|e| e.name == layout::REDUCE_ENTRY_POINT).expect("entry point");
    assert_eq!(ep.workgroup_size, [layout::REDUCE_WORKGROUP_SIZE, 1, 1]);
    assert_eq!(constant_u32(&module, "REDUCE_WORKGROUP_SIZE"), layout::REDUCE_WORKGROUP_SIZE);
    assert_eq!(constant_u32(&module, "REDUCE_MAX_REPS"), layout::REDUCE_MAX_REPS);
    assert_eq!(constant_u32(&module, "REDUCE_OUT_WORDS"), layout::REDUCE_OUT_WORDS);
    assert_eq!(constant_u32(&module, "REDUCE_METRICS") as usize, quadbatch::sweep::METRICS);
    assert_eq!(layout::REDUCE_OUT_WORDS as usize, 2 + 4 * quadbatch::sweep::METRICS);
    for (name, status) in layout::STATUS_CODES {
        if matches!(status, quadbatch::Status::Crashed | quadbatch::Status::Diverged) {
            assert_eq!(constant_u32(&module, &format!("REDUCE_{name}")), status as u32, "{name}");
        }
    }
    for (name, index) in layout::METRIC_CONSTANTS {
        assert_eq!(constant_u32(&module, &format!("REDUCE_{name}")), index, "{name}");
    }
    assert_struct_matches(
        &module,
        "ReduceUniforms",
        rust_layout!(ReduceUniforms {
            drones: u32,
            sets: u32,
            reps: u32,
            model_len: u32,
            model_stride: u32,
            pos_component: u32,
            dims: u32,
            rotors: f32,
            target_x: f32,
            target_y: f32,
            target_z: f32,
            gravity: f32,
            segment: u32,
            _pad1: u32,
            _pad2: u32,
            _pad3: u32,
        }),
    );
    assert_eq!(size_of::<ReduceUniforms>(), layout::REDUCE_UNIFORMS_BYTES);
    for (binding, name, kind) in REDUCE_BINDINGS {
        let (_, g) = module
            .global_variables
            .iter()
            .find(|(_, g)| g.name.as_deref() == Some(name))
            .unwrap_or_else(|| panic!("reduce.wgsl has no binding `{name}`"));
        assert_eq!(g.binding, Some(naga::ResourceBinding { group: 0, binding }), "{name}");
        let want = match kind {
            BindingKind::Uniform => naga::AddressSpace::Uniform,
            BindingKind::StorageRead => naga::AddressSpace::Storage { access: naga::StorageAccess::LOAD },
            BindingKind::StorageReadWrite => {
                naga::AddressSpace::Storage { access: naga::StorageAccess::LOAD | naga::StorageAccess::STORE }
            }
        };
        assert_eq!(g.space, want, "{name}");
    }
    let bound = module.global_variables.iter().filter(|(_, g)| g.binding.is_some()).count();
    assert_eq!(bound, REDUCE_BINDINGS.len(), "reduce.wgsl binds more than the host");
    let pipeline = naga::back::spv::PipelineOptions {
        shader_stage: naga::ShaderStage::Compute,
        entry_point: layout::REDUCE_ENTRY_POINT.into(),
    };
    naga::back::spv::write_vec(&module, &info, &naga::back::spv::Options::default(), Some(&pipeline))
        .unwrap_or_else(|e| panic!("reduce.wgsl to SPIR-V: {e}"));
}

/// The device's nearest ranks `ceil(k / 2)` and `ceil(9 k / 10)` in integers are the
/// host's `ceil(q k)` in `f64` for every set size the device reduces.
#[test]
#[allow(clippy::manual_div_ceil)] // written as `reduce.wgsl` computes them
fn reduce_nearest_ranks_match_the_host() {
    for k in 1..=layout::REDUCE_MAX_REPS as usize {
        assert_eq!((k + 1) / 2, (0.5 * k as f64).ceil() as usize, "p50 of {k}");
        assert_eq!(((9 * k + 9) / 10).max(1), (0.9 * k as f64).ceil() as usize, "p90 of {k}");
    }
}
