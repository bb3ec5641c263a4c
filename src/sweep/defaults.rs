//! The built-in defaults of the sweep spec's tables: what a spec that leaves a table or
//! key out gets.

use super::spec::{CostSpec, OutputSpec, RandomizeSpec, SimSettings, Statistic, TaskKind, TaskSpec};
use crate::batch::{ControllerKind, SimConfig};

impl Default for SimSettings {
    fn default() -> Self {
        let c = SimConfig::default();
        SimSettings {
            dt: c.dt,
            integrator: c.integrator,
            controller: ControllerKind::Cascaded,
            ctrl_decimation: c.ctrl_decimation as i64,
            feedforward: c.feedforward,
            duration: 5.0,
            settle_band: c.settle_band,
            ground: true,
            ground_z: 0.0,
            max_position: c.max_position,
            max_rate: c.max_rate,
        }
    }
}

impl Default for TaskSpec {
    fn default() -> Self {
        TaskSpec { kind: TaskKind::Step, start: Some([0.0, 0.0, 1.0]), target: Some([1.0, 0.0, 1.5]), yaw: 0.0 }
    }
}

impl Default for RandomizeSpec {
    fn default() -> Self {
        RandomizeSpec {
            common: true,
            mass: 0.0,
            inertia: 0.0,
            thrust_coeff: 0.0,
            rotor_tau: 0.0,
            arm_length: 0.0,
            position: [0.0; 3],
            velocity: [0.0; 3],
            tilt: 0.0,
            yaw: 0.0,
            wind: [0.0; 3],
        }
    }
}

impl Default for CostSpec {
    fn default() -> Self {
        CostSpec {
            statistic: Statistic::Mean,
            rms_error: 1.0,
            ise: 0.0,
            max_error: 0.0,
            final_error: 0.0,
            settle_time: 0.0,
            effort: 0.0,
            saturation: 0.0,
            failure_rate: 10.0,
        }
    }
}

impl Default for OutputSpec {
    fn default() -> Self {
        OutputSpec { top: 10, heatmap_bins: 24, heatmaps: None }
    }
}
