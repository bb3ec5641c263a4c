//! CPU only (naga, no adapter needed): the planar WGSL program builds for every
//! integrator and controller, and its host structs, constants and bindings match Rust.

use super::wgsl::{
    assert_bindings, assert_builds_for_every_pipeline, assert_slab_constants_match, assert_step_uniforms_match,
    assert_struct_matches, constant_u32, parse, rust_layout, validate,
};
use quadbatch::batch::ControllerKind;
use quadbatch::gpu::wgpu::naga;
use quadbatch::gpu::GpuVehicle;
use quadbatch::planar::layout;
use quadbatch::planar::{PlanarGains, PlanarModel, PlanarReference};

fn parse_planar() -> (naga::Module, naga::valid::ModuleInfo) {
    let module = parse("the planar program", <quadbatch::Planar as GpuVehicle>::PROGRAM.source);
    let info = validate("the planar program", &module);
    (module, info)
}

/// The planar program specialized for every integrator and both of its controllers
/// validates and translates to SPIR-V.
#[test]
fn planar_program_builds_for_every_integrator_and_controller() {
    let (module, info) = parse_planar();
    let controllers = [ControllerKind::Cascaded, ControllerKind::Direct];
    assert_builds_for_every_pipeline(&module, &info, layout::PLANAR_ENTRY_POINT, &controllers);
}

/// Host structs, shared constants and bindings of the planar program agree with Rust,
/// and `shaders/README.md` lists every planar binding.
#[test]
fn planar_layouts_constants_and_bindings_match_rust() {
    let (module, _) = parse_planar();
    assert_struct_matches(
        &module,
        "PlanarModel",
        rust_layout!(PlanarModel<f32> {
            mass: f32, inv_mass: f32, inertia: f32, inv_inertia: f32, arm: f32, inv_two_arm: f32,
            drag: [f32; 2], thrust_min: f32, thrust_max: f32, lag_up: f32, lag_down: f32,
            ext_force: [f32; 2], ext_torque: f32,
        }),
    );
    assert_struct_matches(
        &module,
        "PlanarGains",
        rust_layout!(PlanarGains<f32> {
            kp_pos: [f32; 2], kd_pos: [f32; 2], ki_pos: [f32; 2], i_limit: [f32; 2], kp_att: f32, kd_att: f32,
        }),
    );
    assert_struct_matches(
        &module,
        "PlanarReference",
        rust_layout!(PlanarReference<f32> { pos: [f32; 2], vel: [f32; 2], acc: [f32; 2], jerk: [f32; 2], snap: [f32; 2] }),
    );
    // The shared uniform struct of `slab.wgsl`, as this program sees it.
    assert_step_uniforms_match(&module);
    assert_eq!(constant_u32(&module, "PLANAR_MODEL_FLOATS") as usize, quadbatch::planar::PLANAR_MODEL_FLOATS);
    assert_eq!(constant_u32(&module, "PLANAR_STATE_COMPONENTS"), layout::PLANAR_STATE_COMPONENTS);
    assert_eq!(layout::PLANAR_STATE_COMPONENTS as usize, quadbatch::planar::PLANAR_STATE_FLOATS);
    for (name, index) in layout::PLANAR_STATE_FIELD_CONSTANTS {
        assert_eq!(constant_u32(&module, name), index, "{name}");
    }
    let mut order = Vec::new();
    layout::PLANAR_STATE_INDEX.map(|&c| order.push(c));
    assert_eq!(order, (0..layout::PLANAR_STATE_COMPONENTS).collect::<Vec<_>>(), "field order of PlanarState");
    assert_slab_constants_match(&module, layout::PLANAR_ENTRY_POINT);
    let min_thrust_acc = module
        .constants
        .iter()
        .find(|(_, c)| c.name.as_deref() == Some("MIN_THRUST_ACC"))
        .map(|(_, c)| &module.global_expressions[c.init]);
    assert!(
        matches!(min_thrust_acc, Some(naga::Expression::Literal(naga::Literal::F32(v))) if *v == quadbatch::planar::MIN_THRUST_ACC as f32),
        "MIN_THRUST_ACC: {min_thrust_acc:?}"
    );

    assert_bindings(&module, &layout::PLANAR_BINDINGS, "planar");
}
