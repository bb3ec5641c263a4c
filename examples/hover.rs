//! The smallest program: 1000 Crazyflies 1 m below their setpoint, 5 s of flight.
//!
//! `cargo run --release --example hover`

use quadbatch::{InitialState, Setpoint, Sim};

fn main() -> Result<(), quadbatch::Error> {
    let mut sim = Sim::builder(1000)
        .initial(InitialState::at([0.0, 0.0, 0.0]))
        .setpoints(Setpoint::at([0.0, 0.0, 1.0], 0.0))
        .build()?;
    sim.step(2500)?; // 5 s at dt = 2 ms
    let z = &sim.state().pos[2]; // one contiguous array per component
    let worst = z.iter().map(|z| (z - 1.0).abs()).fold(0.0, f32::max);
    println!(
        "{} drones on {}: worst altitude error after {:.1} s: {worst:.2e} m",
        sim.drones(),
        sim.backend_note(),
        sim.time()
    );
    println!(
        "drone 0: RMS error {:.3} m, settled after {:.2} s",
        sim.metrics().rms_error(0),
        sim.metrics().settle_time[0][0]
    );
    Ok(())
}
