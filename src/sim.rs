//! [`Sim`]: the library's front door. Build a batch with [`SimBuilder`], advance it with
//! [`Sim::step`], read state, status and metrics.

use crate::batch::{InitialState, Metrics, PerDrone, QuadState, SimConfig, Status};
use crate::control::{Gains, Reference, Setpoint};
use crate::cpu::CpuBackend;
use crate::error::{Error, Result};
use crate::model::presets::Preset;
use crate::model::{speed_from_thrust, Disturbance, DroneModel, QuadParams};

/// Everything a backend advances: per-drone constants (1 or N values each), SoA state,
/// metrics and status, and the step counter.
#[derive(Clone, Debug)]
pub struct Batch {
    pub(crate) drones: usize,
    pub(crate) models: Vec<DroneModel>,
    pub(crate) gains: Vec<Gains>,
    pub(crate) refs: Vec<Reference>,
    pub(crate) config: SimConfig,
    pub(crate) state: QuadState,
    pub(crate) metrics: Metrics,
    pub(crate) status: Vec<u32>,
    pub(crate) step: u64,
}

/// Which compute backend runs the batch.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum BackendKind {
    /// The rayon CPU backend (the reference).
    #[default]
    Cpu,
}

impl BackendKind {
    /// Lower-case name.
    pub fn name(self) -> &'static str {
        match self {
            BackendKind::Cpu => "cpu",
        }
    }
}

/// Collects and validates what a batch of drones needs.
#[derive(Clone, Debug)]
pub struct SimBuilder {
    drones: usize,
    params: PerDrone<QuadParams>,
    gains: PerDrone<Gains>,
    setpoints: PerDrone<Setpoint>,
    initial: PerDrone<InitialState>,
    disturbances: PerDrone<Disturbance>,
    config: SimConfig,
    cpu: CpuBackend,
}

impl SimBuilder {
    /// `drones` Crazyflies with default gains, hovering at (0, 0, 1) with that setpoint.
    pub fn new(drones: usize) -> Self {
        SimBuilder {
            drones,
            params: Preset::Crazyflie.params().into(),
            gains: Preset::Crazyflie.gains().into(),
            setpoints: Setpoint::at([0.0, 0.0, 1.0], 0.0).into(),
            initial: InitialState::at([0.0, 0.0, 1.0]).into(),
            disturbances: Disturbance::default().into(),
            config: SimConfig::default(),
            cpu: CpuBackend::default(),
        }
    }

    /// Uses a preset's parameters and default gains for every drone.
    pub fn preset(mut self, preset: Preset) -> Self {
        self.params = preset.params().into();
        self.gains = preset.gains().into();
        self
    }

    /// Physical parameters (shared or per drone).
    pub fn params(mut self, params: impl Into<PerDrone<QuadParams>>) -> Self {
        self.params = params.into();
        self
    }

    /// Controller gains (shared or per drone).
    pub fn gains(mut self, gains: impl Into<PerDrone<Gains>>) -> Self {
        self.gains = gains.into();
        self
    }

    /// Setpoints (shared or per drone).
    pub fn setpoints(mut self, setpoints: impl Into<PerDrone<Setpoint>>) -> Self {
        self.setpoints = setpoints.into();
        self
    }

    /// Initial states (shared or per drone). Rotors start at hover speed.
    pub fn initial(mut self, initial: impl Into<PerDrone<InitialState>>) -> Self {
        self.initial = initial.into();
        self
    }

    /// Constant external disturbances (shared or per drone).
    pub fn disturbances(mut self, disturbances: impl Into<PerDrone<Disturbance>>) -> Self {
        self.disturbances = disturbances.into();
        self
    }

    /// Time step, integrator, control rate and status thresholds.
    pub fn config(mut self, config: SimConfig) -> Self {
        self.config = config;
        self
    }

    /// The CPU backend to use (e.g. with a forced instruction set).
    pub fn cpu_backend(mut self, cpu: CpuBackend) -> Self {
        self.cpu = cpu;
        self
    }

    /// Validates everything and lays out the batch.
    pub fn build(self) -> Result<Sim> {
        let n = self.drones;
        if n == 0 {
            return Err(Error::invalid("drones", 0, "at least 1 drone"));
        }
        self.config.validate()?;
        self.params.check_len("params", n)?;
        self.gains.check_len("gains", n)?;
        self.setpoints.check_len("setpoints", n)?;
        self.initial.check_len("initial", n)?;
        self.disturbances.check_len("disturbances", n)?;

        for (k, d) in self.disturbances.values().iter().enumerate() {
            d.validate(&indexed("disturbances", k, self.disturbances.len()))?;
        }
        // One model per distinct (params, disturbance) index: 1 if both are shared.
        let model_len = self.params.len().max(self.disturbances.len());
        let models = (0..model_len)
            .map(|i| {
                let field = indexed("params", i, self.params.len());
                let (p, d) = (self.params.get(i).copied(), self.disturbances.get(i).copied());
                DroneModel::new(&p.unwrap_or_else(|| Preset::Crazyflie.params()), &d.unwrap_or_default(), self.config.dt, &field)
            })
            .collect::<Result<Vec<_>>>()?;
        let gains = self.gains.try_map("gains", |g, f| g.validate(f).map(|_| *g))?.into_values();
        let refs = self.setpoints.try_map("setpoints", |s, f| s.validate(f).map(|_| s.reference()))?.into_values();
        for (k, s) in self.initial.values().iter().enumerate() {
            s.validate(&indexed("initial", k, self.initial.len()))?;
        }

        let mut state = QuadState::zeros(n);
        for i in 0..n {
            let init = self.initial.get(i).copied().unwrap_or_default();
            let m = &models[i % models.len()];
            let qn = init.attitude.iter().map(|x| x * x).sum::<f32>().sqrt();
            let hover = speed_from_thrust(m.inv_k_f, (m.mass * crate::model::GRAVITY as f32 / 4.0).clamp(m.thrust_min, m.thrust_max));
            let s = QuadState {
                pos: init.position,
                vel: init.velocity,
                quat: init.attitude.map(|x| x / qn),
                omega: init.omega,
                rotor_speed: [hover; 4],
                rotor_cmd: [hover; 4],
                pos_int: [0.0; 3],
            };
            state.set_drone(i, &s);
        }

        let batch = Batch {
            drones: n,
            models,
            gains,
            refs,
            config: self.config,
            state,
            metrics: Metrics::zeros(n),
            status: vec![Status::Running as u32; n],
            step: 0,
        };
        Ok(Sim { batch, cpu: self.cpu })
    }
}

fn indexed(field: &str, k: usize, len: usize) -> String {
    if len == 1 {
        field.to_string()
    } else {
        format!("{field}[{k}]")
    }
}

/// A batch of drones and the backend that advances it.
#[derive(Clone, Debug)]
pub struct Sim {
    batch: Batch,
    cpu: CpuBackend,
}

impl Sim {
    /// Starts building a batch of `drones` drones.
    pub fn builder(drones: usize) -> SimBuilder {
        SimBuilder::new(drones)
    }

    /// Advances every running drone by `steps` physics steps. Host state, metrics and
    /// status are current when it returns.
    pub fn step(&mut self, steps: u32) -> Result<()> {
        self.cpu.advance(&mut self.batch, steps);
        Ok(())
    }

    /// Number of drones.
    pub fn drones(&self) -> usize {
        self.batch.drones
    }

    /// Physics steps taken so far.
    pub fn steps_taken(&self) -> u64 {
        self.batch.step
    }

    /// Simulated time (s).
    pub fn time(&self) -> f64 {
        self.batch.step as f64 * self.batch.config.dt as f64
    }

    /// The settings.
    pub fn config(&self) -> &SimConfig {
        &self.batch.config
    }

    /// The state of every drone (structure of arrays).
    pub fn state(&self) -> &QuadState {
        &self.batch.state
    }

    /// The metrics of every drone.
    pub fn metrics(&self) -> &Metrics {
        &self.batch.metrics
    }

    /// Raw status codes (see [`Status`]), one per drone.
    pub fn status_codes(&self) -> &[u32] {
        &self.batch.status
    }

    /// Status of drone `i`.
    pub fn status(&self, i: usize) -> Status {
        Status::from_code(self.batch.status[i])
    }

    /// Replaces the setpoints (shared or per drone).
    pub fn set_setpoints(&mut self, setpoints: impl Into<PerDrone<Setpoint>>) -> Result<()> {
        let sp = setpoints.into();
        sp.check_len("setpoints", self.batch.drones)?;
        self.batch.refs = sp.try_map("setpoints", |s, f| s.validate(f).map(|_| s.reference()))?.into_values();
        Ok(())
    }

    /// The CPU backend in use.
    pub fn cpu_backend(&self) -> &CpuBackend {
        &self.cpu
    }

    /// Which backend runs this batch.
    pub fn backend(&self) -> BackendKind {
        BackendKind::Cpu
    }
}
