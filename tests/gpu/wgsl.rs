//! CPU-only helpers of the naga checks in `gpu::layout` (the quadrotor program and every
//! file) and `gpu::planar_layout` (the planar program): parsing and validating WGSL,
//! reading its constants, and comparing its structs, bindings and pipelines with the Rust
//! side.

use quadbatch::batch::ControllerKind;
use quadbatch::gpu::layout::{self, Binding, BindingKind, StepUniforms};
use quadbatch::gpu::shader::REDUCE_PROGRAM;
use quadbatch::gpu::wgpu::naga;
use quadbatch::gpu::GpuVehicle;
use quadbatch::{Integrator, Planar, Quadrotor};
use std::collections::BTreeSet;
use std::mem::{offset_of, size_of};

/// Parses `source` (a file with its requirements, or a whole program) or panics with
/// naga's message.
pub fn parse(what: &str, source: &str) -> naga::Module {
    naga::front::wgsl::parse_str(source)
        .unwrap_or_else(|e| panic!("{what} does not parse:\n{}", e.emit_to_string(source)))
}

/// Validates `module` with every check and no optional capability, or panics.
pub fn validate(what: &str, module: &naga::Module) -> naga::valid::ModuleInfo {
    naga::valid::Validator::new(naga::valid::ValidationFlags::all(), naga::valid::Capabilities::default())
        .validate(module)
        .unwrap_or_else(|e| panic!("{what} does not validate: {e:?}"))
}

/// Every WGSL file compiled into the library once, `(file name, source)`: the files of
/// each vehicle's program in its concatenation order (the shared files first, with the
/// quadrotor's), then `reduce.wgsl`.
pub fn all_sources() -> Vec<(&'static str, &'static str)> {
    let mut all: Vec<(&'static str, &'static str)> = Vec::new();
    for program in [<Quadrotor as GpuVehicle>::PROGRAM, <Planar as GpuVehicle>::PROGRAM] {
        for &(name, source) in program.sources {
            if !all.iter().any(|&(n, _)| n == name) {
                all.push((name, source));
            }
        }
    }
    for &(name, source) in
        quadbatch::gpu::passes::ENV_QUAD_SOURCES.iter().chain(quadbatch::gpu::passes::ENV_PLANAR_SOURCES)
    {
        if !all.iter().any(|&(n, _)| n == name) {
            all.push((name, source));
        }
    }
    all.push(("reduce.wgsl", REDUCE_PROGRAM));
    all.push(("scatter.wgsl", quadbatch::gpu::passes::SCATTER_PROGRAM));
    all
}

/// The crate's `shaders/` folder.
pub fn shader_dir() -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("shaders")
}

/// The literal a WGSL `const` is initialized with.
pub fn constant(module: &naga::Module, name: &str) -> naga::Literal {
    let (_, c) = module
        .constants
        .iter()
        .find(|(_, c)| c.name.as_deref() == Some(name))
        .unwrap_or_else(|| panic!("WGSL has no constant `{name}`"));
    match module.global_expressions[c.init] {
        naga::Expression::Literal(l) => l,
        ref other => panic!("`{name}` is not a literal: {other:?}"),
    }
}

/// A WGSL `u32` constant.
pub fn constant_u32(module: &naga::Module, name: &str) -> u32 {
    match constant(module, name) {
        naga::Literal::U32(v) => v,
        other => panic!("`{name}` is not a u32: {other:?}"),
    }
}

/// `(size, [(member, offset, size)])` of a Rust struct, for [`assert_struct_matches`].
macro_rules! rust_layout {
    ($t:ty { $($f:ident : $ft:ty),* $(,)? }) => {
        (std::mem::size_of::<$t>(), vec![$((stringify!($f), std::mem::offset_of!($t, $f), std::mem::size_of::<$ft>())),*])
    };
}
pub(crate) use rust_layout;

/// The WGSL struct `name` has the Rust struct's size and members (names, offsets, sizes).
pub fn assert_struct_matches(module: &naga::Module, name: &str, (size, fields): (usize, Vec<(&str, usize, usize)>)) {
    let ty = module
        .types
        .iter()
        .find(|(_, t)| t.name.as_deref() == Some(name))
        .unwrap_or_else(|| panic!("WGSL has no struct `{name}`"));
    let naga::TypeInner::Struct { members, span } = &ty.1.inner else { panic!("`{name}` is not a struct") };
    assert_eq!(*span as usize, size, "{name}: WGSL size {span}, Rust size {size}");
    let wgsl: Vec<(String, usize, usize)> = members
        .iter()
        .map(|m| {
            (
                m.name.clone().unwrap_or_default(),
                m.offset as usize,
                module.types[m.ty].inner.size(module.to_ctx()) as usize,
            )
        })
        .collect();
    let rust: Vec<(String, usize, usize)> = fields.into_iter().map(|(n, o, s)| (n.to_string(), o, s)).collect();
    assert_eq!(wgsl, rust, "{name}: members (name, offset, size) differ between WGSL and Rust");
}

/// The uniforms `StepUniforms` (declared once, in `slab.wgsl`) have the layout of
/// [`StepUniforms`] in `module`.
pub fn assert_step_uniforms_match(module: &naga::Module) {
    assert_struct_matches(module, "StepUniforms", (size_of::<StepUniforms>(), StepUniforms::FIELDS.to_vec()));
    assert_eq!(size_of::<StepUniforms>(), layout::STEP_UNIFORMS_BYTES);
    assert_eq!(offset_of!(StepUniforms, impulse_torque) + 4, layout::STEP_UNIFORMS_BYTES);
}

/// `module` declares exactly the bindings of `table` (group 0, binding, access), and
/// `shaders/README.md` has a row starting `| {program} | {binding} | `{name}` |` for each.
pub fn assert_bindings(module: &naga::Module, table: &[Binding], program: &str) {
    let readme = std::fs::read_to_string(shader_dir().join("README.md")).expect("shaders/README.md");
    for &(binding, name, kind) in table {
        let (_, g) = module
            .global_variables
            .iter()
            .find(|(_, g)| g.name.as_deref() == Some(name))
            .unwrap_or_else(|| panic!("WGSL ({program}) has no binding `{name}`"));
        assert_eq!(g.binding, Some(naga::ResourceBinding { group: 0, binding }), "{program}: {name}");
        let want = match kind {
            BindingKind::Uniform => naga::AddressSpace::Uniform,
            BindingKind::StorageRead => naga::AddressSpace::Storage { access: naga::StorageAccess::LOAD },
            BindingKind::StorageReadWrite => {
                naga::AddressSpace::Storage { access: naga::StorageAccess::LOAD | naga::StorageAccess::STORE }
            }
        };
        assert_eq!(g.space, want, "{program}: {name}");
        let row = format!("| {program} | {binding} | `{name}` |");
        assert!(readme.contains(&row), "shaders/README.md has no row starting `{row}`");
    }
    let bound = module.global_variables.iter().filter(|(_, g)| g.binding.is_some()).count();
    assert_eq!(bound, table.len(), "the shader ({program}) binds more than the host");
    // Within the WebGPU default limit, so a device requested with default limits runs it.
    let storage = table.iter().filter(|b| b.2 != BindingKind::Uniform).count() as u32;
    assert!(
        storage <= quadbatch::gpu::wgpu::Limits::default().max_storage_buffers_per_shader_stage,
        "{program}: {storage} storage bindings exceed wgpu's default limit"
    );
}

/// `module` has exactly the integrator, controller and step-switch overrides, and
/// specialized for every integrator, each of `controllers` and every combination of the
/// switches (trajectory, gusts, impulses, anisotropic drag, drag and rate feed-forward) it validates and translates to SPIR-V (what the
/// Vulkan backend does with it) at entry point `entry`.
pub fn assert_builds_for_every_pipeline(
    module: &naga::Module,
    info: &naga::valid::ModuleInfo,
    entry: &str,
    controllers: &[ControllerKind],
) {
    let overrides: BTreeSet<&str> = module.overrides.iter().filter_map(|(_, o)| o.name.as_deref()).collect();
    let switches = [
        layout::TRAJECTORY_OVERRIDE,
        layout::GUSTS_OVERRIDE,
        layout::IMPULSES_OVERRIDE,
        layout::ANISOTROPIC_DRAG_OVERRIDE,
        layout::FF_DRAG_OVERRIDE,
        layout::FF_RATES_OVERRIDE,
    ];
    let mut expected = BTreeSet::from([layout::INTEGRATOR_OVERRIDE, layout::CONTROLLER_OVERRIDE]);
    expected.extend(switches);
    assert_eq!(overrides, expected);
    for integrator in Integrator::ALL {
        for &controller in controllers {
            for on in 0..1u32 << switches.len() {
                let mut constants = naga::back::PipelineConstants::default();
                constants.insert(layout::INTEGRATOR_OVERRIDE.to_string(), layout::integrator_code(integrator) as f64);
                let code = layout::controller_code(controller).expect("code") as f64;
                constants.insert(layout::CONTROLLER_OVERRIDE.to_string(), code);
                for (k, name) in switches.iter().enumerate() {
                    constants.insert(name.to_string(), (on >> k & 1) as f64);
                }
                let what = format!("{entry} {integrator:?}/{controller:?}, switches {on:06b}");
                let stage = Some((naga::ShaderStage::Compute, entry));
                let (m, i) = naga::back::pipeline_constants::process_overrides(module, info, stage, &constants)
                    .unwrap_or_else(|e| panic!("{what}: {e:?}"));
                let pipeline = naga::back::spv::PipelineOptions {
                    shader_stage: naga::ShaderStage::Compute,
                    entry_point: entry.into(),
                };
                let spv = naga::back::spv::write_vec(&m, &i, &naga::back::spv::Options::default(), Some(&pipeline))
                    .unwrap_or_else(|e| panic!("{what}: SPIR-V: {e:?}"));
                assert!(spv.len() > 1000, "{what}: suspiciously small SPIR-V");
            }
        }
    }
}

/// The constants `slab.wgsl` shares with Rust (workgroup size, metric components, status
/// codes) have their Rust values in `module`, and `entry` runs workgroups of that size.
pub fn assert_slab_constants_match(module: &naga::Module, entry: &str) {
    assert_eq!(constant_u32(module, "WORKGROUP_SIZE"), layout::WORKGROUP_SIZE);
    let ep = module.entry_points.iter().find(|e| e.name == entry).expect("entry point");
    assert_eq!(ep.stage, naga::ShaderStage::Compute);
    assert_eq!(ep.workgroup_size, [layout::WORKGROUP_SIZE, 1, 1]);
    assert_eq!(constant_u32(module, "METRIC_COMPONENTS"), layout::METRIC_COMPONENTS);
    for (name, index) in layout::METRIC_CONSTANTS {
        assert_eq!(constant_u32(module, name), index, "{name}");
    }
    for (name, status) in layout::STATUS_CODES {
        assert_eq!(constant_u32(module, name), status as u32, "{name}");
    }
}
