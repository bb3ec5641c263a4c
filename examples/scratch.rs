use quadbatch::*;
fn main() {
    for preset in Preset::ALL {
        let mut sim = Sim::builder(4).preset(preset)
            .initial(InitialState::at([0.0, 0.0, 0.0]))
            .setpoints(PerDrone::per_drone(vec![Setpoint::at([1.0,0.0,0.0],0.0), Setpoint::at([0.0,0.0,1.0],0.0), Setpoint::at([0.0,0.0,0.0],1.0), Setpoint::at([0.0,0.0,0.0],0.0)]))
            .build().unwrap();
        for t in 0..10 {
            sim.step(250).unwrap();
            let s = sim.state();
            println!("{:?} t={:.1} d0 x={:.3} z={:.3} | d1 z={:.3} | d2 qz={:.3} qw={:.3} | d3 z={:.4} | sat {:.3} {:?}", preset, sim.time(), s.pos[0][0], s.pos[2][0], s.pos[2][1], s.quat[2][2], s.quat[3][2], s.pos[2][3], sim.metrics().sat_time[0][0], (0..4).map(|i| sim.status(i)).collect::<Vec<_>>());
            let _ = t;
        }
    }
    let n = 65536;
    let mut sim = Sim::builder(n).initial(InitialState::at([0.0,0.0,0.0])).build().unwrap();
    let t0 = std::time::Instant::now();
    sim.step(500).unwrap();
    let dt = t0.elapsed().as_secs_f64();
    println!("{} drone-steps/s simd {:?}", n as f64 * 500.0 / dt, sim.cpu_simd());
}
