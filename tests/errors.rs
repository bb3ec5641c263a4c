//! Bad input gets a typed error naming the field; a diverging drone is flagged and the
//! rest of the batch is unaffected.

use quadbatch::{
    ControllerKind, Disturbance, Error, Gains, InitialState, PerDrone, Preset, QuadParams, Sim, SimConfig, Status,
};

fn field_of(e: Error) -> String {
    match e {
        Error::InvalidValue { field, .. } => field,
        Error::PerDroneLength { field, .. } => field,
        Error::Length { field, .. } => field,
        Error::SingularMixer { field, .. } => field,
        other => panic!("unexpected error {other}"),
    }
}

fn with_params(p: QuadParams) -> Error {
    Sim::builder(4).params(p).build().unwrap_err()
}

#[test]
fn bad_physical_parameters_name_the_field() {
    let base = Preset::Crazyflie.params();
    assert_eq!(field_of(with_params(QuadParams { mass: -0.1, ..base })), "params.mass");
    assert_eq!(field_of(with_params(QuadParams { mass: 0.0, ..base })), "params.mass");
    assert_eq!(field_of(with_params(QuadParams { mass: f32::NAN, ..base })), "params.mass");
    assert_eq!(field_of(with_params(QuadParams { inertia: [1e-5, 0.0, 2e-5], ..base })), "params.inertia[1]");
    assert_eq!(field_of(with_params(QuadParams { inertia: [1e-5, -1e-5, 2e-5], ..base })), "params.inertia[1]");
    // Not a physical body: Jz > Jx + Jy.
    assert_eq!(field_of(with_params(QuadParams { inertia: [1e-5, 1e-5, 3e-5], ..base })), "params.inertia[2]");
    assert_eq!(field_of(with_params(QuadParams { thrust_max: base.thrust_min, ..base })), "params.thrust_max");
    assert_eq!(field_of(with_params(QuadParams { tau_up: -0.01, ..base })), "params.tau_up");
    assert_eq!(field_of(with_params(QuadParams { drag: [0.0, f32::INFINITY, 0.0], ..base })), "params.drag[1]");
    let mut coincident = base;
    coincident.rotors[1].position = coincident.rotors[0].position;
    coincident.rotors[2].position = coincident.rotors[0].position;
    assert!(matches!(with_params(coincident), Error::SingularMixer { .. }));

    // Per drone: the index is in the name, and the message says what was expected.
    let mut list = vec![base; 4];
    list[2].mass = -1.0;
    let e = Sim::builder(4).params(PerDrone::each(list)).build().unwrap_err();
    let msg = e.to_string();
    assert!(msg.contains("params[2].mass") && msg.contains("> 0"), "{msg}");
}

#[test]
fn bad_gains_and_settings_name_the_field() {
    let g = Gains { kp_pos: [1.0, f32::NAN, 1.0], ..Preset::Crazyflie.gains() };
    assert_eq!(field_of(Sim::builder(2).gains(g).build().unwrap_err()), "gains.kp_pos[1]");
    let mut gs = vec![Preset::Crazyflie.gains(); 3];
    gs[1].kd_att[2] = -5.0;
    assert_eq!(field_of(Sim::builder(3).gains(PerDrone::each(gs)).build().unwrap_err()), "gains[1].kd_att[2]");
    let c = |config: SimConfig| field_of(Sim::builder(2).config(config).build().unwrap_err());
    assert_eq!(c(SimConfig { dt: 0.0, ..SimConfig::default() }), "config.dt");
    assert_eq!(c(SimConfig { dt: -1e-3, ..SimConfig::default() }), "config.dt");
    assert_eq!(c(SimConfig { ctrl_decimation: 0, ..SimConfig::default() }), "config.ctrl_decimation");
    let i = InitialState { attitude: [0.0; 4], ..Default::default() };
    assert_eq!(field_of(Sim::builder(2).initial(i).build().unwrap_err()), "initial.attitude");
    assert_eq!(field_of(Sim::builder(0).build().unwrap_err()), "drones");
}

#[test]
fn wrong_lengths_are_errors() {
    match Sim::builder(10).gains(PerDrone::each(vec![Preset::Crazyflie.gains(); 3])).build().unwrap_err() {
        Error::PerDroneLength { field, got, drones } => assert_eq!((field.as_str(), got, drones), ("gains", 3, 10)),
        e => panic!("{e}"),
    }
    let e = Sim::builder(10).initial(PerDrone::each(vec![InitialState::default(); 11])).build().unwrap_err();
    assert!(e.to_string().contains("`initial` has 11 values; expected 1 (shared) or 10"), "{e}");
    let mut sim = Sim::builder(3)
        .config(SimConfig { controller: ControllerKind::Direct, ..SimConfig::default() })
        .build()
        .unwrap();
    match sim.set_rotor_thrusts(&[0.1; 11]).unwrap_err() {
        Error::Length { got, expected, .. } => assert_eq!((got, expected), (11, 12)),
        e => panic!("{e}"),
    }
    let mut bad = [0.05f32; 12];
    bad[7] = f32::NAN;
    assert_eq!(field_of(sim.set_rotor_thrusts(&bad).unwrap_err()), "rotor thrusts[7]");
}

#[test]
fn a_diverging_drone_is_flagged_and_leaves_the_others_alone() {
    let n = 40;
    let good = Preset::Crazyflie.gains();
    // Drone 5 (lane 5 of the first 16-lane group): a gain so large that, 10 m from its
    // setpoint, the commanded acceleration overflows f32.
    let mut gains = vec![good; n];
    gains[5] = Gains { kp_pos: [1e38; 3], ..good };
    let mut initial = vec![InitialState::at([0.3, 0.0, 0.5]); n];
    initial[5] = InitialState::at([10.0, 0.0, 1.0]);
    // Drone 37 (in the partial tail group): pushed out of the bounded box by 1 kN.
    let mut pushes = vec![Disturbance::default(); n];
    pushes[37].force = [1e3, 0.0, 0.0];
    let build = |gains: Vec<Gains>, pushes: Vec<Disturbance>| {
        Sim::builder(n)
            .initial(PerDrone::each(initial.clone()))
            .gains(PerDrone::each(gains))
            .disturbances(PerDrone::each(pushes))
            .build()
            .unwrap()
    };
    let mut sim = build(gains, pushes);
    let mut clean = build(vec![good; n], vec![Disturbance::default(); n]);
    sim.step(1000).unwrap();
    clean.step(1000).unwrap();
    for i in 0..n {
        if i == 5 || i == 37 {
            assert_eq!(sim.status(i), Status::Diverged, "drone {i}");
            let s = sim.state().drone(i);
            assert!(
                s.pos.iter().chain(&s.quat).chain(&s.omega).all(|x| x.is_finite()),
                "frozen state of {i} must stay finite: {s:?}"
            );
            assert!(sim.metrics().drone(i).active_time[0] < 0.5, "drone {i} kept flying");
        } else {
            assert_eq!(sim.status(i), Status::Running, "drone {i}");
            assert_eq!(sim.state().drone(i), clean.state().drone(i), "drone {i} was affected by its neighbour");
            assert_eq!(sim.metrics().drone(i), clean.metrics().drone(i));
        }
    }
}

#[test]
fn crashing_into_the_ground_is_flagged() {
    let config = SimConfig { ground_z: Some(0.0), controller: ControllerKind::Direct, ..SimConfig::default() };
    let mut sim = Sim::builder(2).initial(InitialState::at([0.0, 0.0, 0.5])).config(config).build().unwrap();
    sim.set_rotor_thrusts(&[0.0, 0.0, 0.0, 0.0, 0.1, 0.1, 0.1, 0.1]).unwrap();
    sim.step(1000).unwrap();
    assert_eq!(sim.status(0), Status::Crashed);
    assert_eq!(sim.status(1), Status::Running); // full thrust: climbs
                                                // Frozen where it crashed: just below the ground, not falling on.
    let z = sim.state().pos[2][0];
    assert!((-0.05..0.0).contains(&z), "crashed drone at z = {z}");
    let t = sim.metrics().drone(0).active_time[0];
    assert!((t - (2.0 * 0.5 / 9.81f32).sqrt()).abs() < 0.06, "fell for {t} s");
}
