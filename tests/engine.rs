//! The generic engine's front end, the same for every vehicle: one API on the quadrotor
//! and the planar drone, and the change counters that tell a device copy what to upload
//! (a learning loop's `set_rotor_thrusts` changes only the rotor-command components, a
//! `set_setpoints` only the references).

use quadbatch::batch::Versions;
use quadbatch::{BackendKind, ControllerKind, PlanarReference, PlanarSim, Setpoint, Sim, SimConfig};

/// The indices whose counters differ between `a` and `b`.
fn moved(a: &[u64], b: &[u64]) -> Vec<usize> {
    a.iter().zip(b).enumerate().filter(|(_, (x, y))| x != y).map(|(k, _)| k).collect()
}

fn diff(before: &Versions, after: &Versions) -> (Vec<usize>, Vec<usize>, bool, bool) {
    (
        moved(&before.constants, &after.constants),
        moved(&before.state, &after.state),
        before.trajectories != after.trajectories,
        before.data != after.data,
    )
}

#[test]
fn rotor_commands_and_setpoints_move_only_their_own_counters() {
    let config = SimConfig { controller: ControllerKind::Direct, ..SimConfig::default() };
    let mut quad = Sim::builder(40).config(config).build().expect("quadrotor");
    let v0 = quad.batch().versions().clone();
    quad.set_rotor_thrusts(&vec![0.07; 160]).expect("thrusts");
    let v1 = quad.batch().versions().clone();
    // QuadState: pos 3, vel 3, quat 4, omega 3, rotor_speed 4, then rotor_cmd 4.
    assert_eq!(diff(&v0, &v1), (vec![], vec![17, 18, 19, 20], false, false));
    assert!(quad.state().rotor_cmd.iter().all(|c| c.iter().all(|&x| x > 0.0)));
    quad.set_setpoints(Setpoint::at([1.0, 0.0, 1.0], 0.0)).expect("setpoints");
    // Constant arrays: models, gains, references, LQR gains.
    assert_eq!(diff(&v1, quad.batch().versions()), (vec![2], vec![], false, false));

    let mut planar = PlanarSim::builder(40).config(config).build().expect("planar");
    let p0 = planar.batch().versions().clone();
    planar.set_rotor_thrusts(&vec![0.1; 80]).expect("thrusts");
    let p1 = planar.batch().versions().clone();
    // PlanarState: pos 2, vel 2, theta, omega, thrust 2, then thrust_cmd 2.
    assert_eq!(diff(&p0, &p1), (vec![], vec![8, 9], false, false));
    planar.set_setpoints(PlanarReference::at([0.5, 1.0])).expect("setpoints");
    assert_eq!(diff(&p1, planar.batch().versions()), (vec![2], vec![], false, false));
    // Refused input changes nothing.
    assert!(planar.set_rotor_thrusts(&[0.1; 3]).is_err());
    assert!(planar.set_setpoints(PlanarReference::at([f32::NAN, 1.0])).is_err());
    assert_eq!(planar.batch().versions(), &{
        let mut v = p1.clone();
        v.constants[2] += 1;
        v
    });
}

#[test]
fn both_vehicles_answer_the_same_questions_the_same_way() {
    let quad = Sim::builder(3).build().expect("quadrotor");
    let planar = PlanarSim::builder(3).build().expect("planar");
    assert_eq!(quad.cpu_simd(), planar.cpu_simd());
    assert!(quad.cpu_simd().is_some());
    assert_eq!((quad.gpu_slab_count(), planar.gpu_slab_count()), (None, None));
    assert_eq!((quad.backend(), planar.backend()), (BackendKind::Cpu, BackendKind::Cpu));
    assert!(!quad.backend_note().contains("planar"), "{}", quad.backend_note());
    assert!(planar.backend_note().starts_with("cpu backend") && planar.backend_note().ends_with("planar drone"));
    // Memory: 27 (quadrotor) and 14 (planar) state components, 6 metrics and the status,
    // plus one shared value of each constant array.
    assert_eq!(quad.batch().memory_bytes(), 3 * 4 * (27 + 6 + 1) + 4 * (55 + 18 + 19));
    use quadbatch::planar::{PLANAR_GAINS_FLOATS, PLANAR_MODEL_FLOATS, PLANAR_REFERENCE_FLOATS};
    let planar_constants = 4 * (PLANAR_MODEL_FLOATS + PLANAR_GAINS_FLOATS + PLANAR_REFERENCE_FLOATS);
    assert_eq!(planar.batch().memory_bytes(), 3 * 4 * (14 + 6 + 1) + planar_constants);
}

#[test]
fn glam_values_pass_straight_in() {
    let a = Sim::builder(2)
        .initial(quadbatch::InitialState::at(glam::Vec3::new(0.1, -0.2, 0.5)).with_attitude(glam::Quat::IDENTITY))
        .setpoints(Setpoint::at(glam::Vec3::new(0.0, 0.0, 1.0), 0.3))
        .build()
        .expect("glam");
    let b = Sim::builder(2)
        .initial(quadbatch::InitialState::at([0.1, -0.2, 0.5]))
        .setpoints(Setpoint::at([0.0, 0.0, 1.0], 0.3))
        .build()
        .expect("arrays");
    assert_eq!(a.state(), b.state());
    assert_eq!(a.batch().references(), b.batch().references());
    let p = PlanarSim::builder(1).setpoints(PlanarReference::at(glam::Vec2::new(0.5, 1.5))).build().expect("planar");
    assert_eq!(p.target_position(0), [0.5, 1.5]);
}
