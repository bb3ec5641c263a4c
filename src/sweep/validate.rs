//! Validation of a [`SweepSpec`]: every check names the key, e.g.
//! `sweep.gains.kp_pos_xy.min`; the swept gains become [`Dimension`]s.

use super::gains::{GainName, GainSet};
use super::spec::{Dimension, GainRange, Method, Scale, SweepSpec, TaskKind, MAX_GAIN_SETS};
use crate::batch::ControllerKind;
use crate::error::{Error, Result};
use crate::planar::PlanarSim;
use crate::scenario::{GainOverrides, VehicleKind};

/// Renames the fields of a batch-builder error into the spec's keys (`config.dt` →
/// `sim.dt`, `config.disturbance.*` → `disturbance.*`, `params` → `vehicle`).
pub(super) fn spec_key(e: Error) -> Error {
    match e {
        Error::InvalidValue { field, value, expected } => {
            let field = if let Some(rest) = field.strip_prefix("config.disturbance") {
                format!("disturbance{rest}")
            } else if let Some(rest) = field.strip_prefix("config.") {
                format!("sim.{rest}")
            } else if let Some(rest) = field.strip_prefix("params") {
                format!("vehicle{rest}")
            } else {
                field
            };
            Error::InvalidValue { field, value, expected }
        }
        other => other,
    }
}

fn bad(field: impl Into<String>, value: impl std::fmt::Display, expected: impl Into<String>) -> Error {
    Error::invalid(field, value, expected)
}

fn finite_non_negative(field: &str, v: f64) -> Result<()> {
    if v.is_finite() && v >= 0.0 {
        Ok(())
    } else {
        Err(bad(field, v, "a finite number >= 0"))
    }
}

fn relative(field: &str, v: f32) -> Result<()> {
    if v.is_finite() && (0.0..1.0).contains(&v) {
        Ok(())
    } else {
        Err(bad(field, v, "a relative spread in [0, 1)"))
    }
}

fn half_widths(field: &str, v: &[f32]) -> Result<()> {
    for (k, &x) in v.iter().enumerate() {
        finite_non_negative(&format!("{field}[{k}]"), x as f64)?;
    }
    Ok(())
}

impl SweepSpec {
    /// Every check of [`SweepSpec::validate`], naming the key (without the file).
    pub(super) fn check(&self) -> Result<()> {
        let s = &self.sim;
        if !(s.dt.is_finite() && s.dt > 0.0 && s.dt <= 0.1) {
            return Err(bad("sim.dt", s.dt, "a time step in (0, 0.1] s"));
        }
        if s.ctrl_decimation < 1 || s.ctrl_decimation > u32::MAX as i64 {
            return Err(bad("sim.ctrl_decimation", s.ctrl_decimation, "an integer >= 1"));
        }
        if !(s.duration.is_finite() && s.duration > 0.0) {
            return Err(bad("sim.duration", s.duration, "a finite horizon > 0 s"));
        }
        if self.steps() > u32::MAX as u64 {
            return Err(bad("sim.duration", s.duration, "at most 2^32 - 1 steps of sim.dt"));
        }
        for (field, v) in
            [("sim.settle_band", s.settle_band), ("sim.max_position", s.max_position), ("sim.max_rate", s.max_rate)]
        {
            if !(v.is_finite() && v > 0.0) {
                return Err(bad(field, v, "a finite number > 0"));
            }
        }
        if !s.ground_z.is_finite() {
            return Err(bad("sim.ground_z", s.ground_z, "a finite height (m)"));
        }
        self.check_vehicle_and_controller()?;
        self.check_task()?;
        self.check_randomize()?;
        self.check_cost_and_output()?;
        self.config().validate().map_err(spec_key)?;
        if self.vehicle_kind() == VehicleKind::Planar {
            // What the planar batch itself refuses (e.g. random gusts and impulses, if it
            // does not support them), found by building one drone, named by spec key.
            let gains = match self.base_set()? {
                GainSet::Planar(g) => g,
                _ => crate::planar::PlanarPreset::Crazyflie.gains(),
            };
            PlanarSim::builder(1)
                .params(self.planar_params()?)
                .gains(gains)
                .config(self.config())
                .build()
                .map_err(spec_key)?;
        }
        let dims = self.dimensions()?;
        let sets = self.gain_set_count_of(&dims)?;
        let reps = self.repetitions()?;
        if sets.checked_mul(reps as u64).is_none_or(|n| n > u32::MAX as u64) {
            return Err(bad(
                "sweep.repetitions",
                reps,
                format!("at most {} drones in all (gain sets × repetitions; {sets} gain sets)", u32::MAX),
            ));
        }
        Ok(())
    }

    fn check_vehicle_and_controller(&self) -> Result<()> {
        let c = self.sim.controller;
        if c == ControllerKind::Direct {
            return Err(bad("sim.controller", c.name(), "`cascaded` or `lqr` (`direct` has no gains to sweep)"));
        }
        if self.lqr.is_some() && c != ControllerKind::Lqr {
            return Err(bad("lqr", "(given)", "no [lqr] table unless sim.controller = \"lqr\""));
        }
        match self.vehicle_kind() {
            VehicleKind::Planar => {
                if c == ControllerKind::Lqr {
                    return Err(bad(
                        "sim.controller",
                        "lqr",
                        "`cascaded` for vehicle.kind = \"planar\" (the planar batch has no LQR controller)",
                    ));
                }
                if self.gains != GainOverrides::default() {
                    return Err(bad(
                        "gains",
                        "overrides",
                        "absent for vehicle.kind = \"planar\" (the planar preset's gains are the base; sweep them by name)",
                    ));
                }
                self.planar_params()?.validate("vehicle")?;
            }
            VehicleKind::Quadrotor => {
                self.params().validate("vehicle")?;
                self.base_gains().validate("gains")?;
                if c == ControllerKind::Lqr {
                    let w = self.lqr_weights()?;
                    for (k, &q) in w.q.iter().enumerate() {
                        finite_non_negative(&format!("lqr.q_diag[{k}]"), q)?;
                    }
                    for (k, &r) in w.r.iter().enumerate() {
                        if !(r.is_finite() && r > 0.0) {
                            return Err(bad(
                                format!("lqr.r_diag[{k}]"),
                                r,
                                "a finite weight > 0 (R must be positive definite)",
                            ));
                        }
                    }
                }
            }
        }
        Ok(())
    }

    fn check_task(&self) -> Result<()> {
        let t = &self.task;
        let planar = self.vehicle_kind() == VehicleKind::Planar;
        let in_plane = "0 for vehicle.kind = \"planar\" (its plane is x–y, y up)";
        if let Some(start) = t.start {
            for (k, &x) in start.iter().enumerate() {
                if !x.is_finite() {
                    return Err(bad(format!("task.start[{k}]"), x, "a finite position (m)"));
                }
            }
            if planar && start[2] != 0.0 {
                return Err(bad("task.start[2]", start[2], in_plane));
            }
        }
        if !t.yaw.is_finite() {
            return Err(bad("task.yaw", t.yaw, "a finite yaw (rad)"));
        }
        if planar && t.yaw != 0.0 {
            return Err(bad("task.yaw", t.yaw, "0 for vehicle.kind = \"planar\" (it has no yaw)"));
        }
        if t.kind != TaskKind::Trajectory && self.trajectory.is_some() {
            return Err(bad("trajectory", "(given)", "no [trajectory] table unless task.kind = \"trajectory\""));
        }
        match t.kind {
            TaskKind::Trajectory => {
                if t.start.is_some() {
                    return Err(bad(
                        "task.start",
                        "(given)",
                        "no start for kind = trajectory (drones start at the trajectory's start, ± randomize.position)",
                    ));
                }
                if t.target.is_some() {
                    return Err(bad("task.target", "(given)", "no target for kind = trajectory"));
                }
                self.trajectory()?;
            }
            TaskKind::Step => {
                let Some(target) = t.target else {
                    return Err(bad("task.target", "(missing)", "a setpoint [x, y, z] (m) for kind = step"));
                };
                for (k, &x) in target.iter().enumerate() {
                    if !x.is_finite() {
                        return Err(bad(format!("task.target[{k}]"), x, "a finite position (m)"));
                    }
                }
                if planar && target[2] != 0.0 {
                    return Err(bad("task.target[2]", target[2], in_plane));
                }
            }
            TaskKind::Hover => {
                if t.target.is_some() {
                    return Err(bad(
                        "task.target",
                        "(given)",
                        "no target for kind = hover (the setpoint is task.start)",
                    ));
                }
            }
        }
        Ok(())
    }

    fn check_randomize(&self) -> Result<()> {
        let r = &self.randomize;
        relative("randomize.mass", r.mass)?;
        relative("randomize.inertia", r.inertia)?;
        relative("randomize.thrust_coeff", r.thrust_coeff)?;
        relative("randomize.rotor_tau", r.rotor_tau)?;
        relative("randomize.arm_length", r.arm_length)?;
        half_widths("randomize.position", &r.position)?;
        half_widths("randomize.velocity", &r.velocity)?;
        half_widths("randomize.wind", &r.wind)?;
        finite_non_negative("randomize.tilt", r.tilt as f64)?;
        finite_non_negative("randomize.yaw", r.yaw as f64)?;
        if r.tilt >= std::f32::consts::FRAC_PI_2 {
            return Err(bad("randomize.tilt", r.tilt, "less than pi/2 rad"));
        }
        let d = &self.disturbance;
        for k in 0..3 {
            if !d.wind[k].is_finite() {
                return Err(bad(format!("disturbance.wind[{k}]"), d.wind[k], "a finite force (N)"));
            }
        }
        if self.vehicle_kind() == VehicleKind::Planar {
            let in_plane = "0 for vehicle.kind = \"planar\" (its plane is x–y, y up)";
            for (field, v) in [
                ("randomize.position[2]", r.position[2]),
                ("randomize.velocity[2]", r.velocity[2]),
                ("randomize.wind[2]", r.wind[2]),
                ("disturbance.wind[2]", d.wind[2]),
            ] {
                if v != 0.0 {
                    return Err(bad(field, v, in_plane));
                }
            }
            if r.thrust_coeff != 0.0 {
                return Err(bad(
                    "randomize.thrust_coeff",
                    r.thrust_coeff,
                    "0 for vehicle.kind = \"planar\" (the planar model sets thrusts, it has no thrust coefficient)",
                ));
            }
            if r.yaw != 0.0 {
                return Err(bad(
                    "randomize.yaw",
                    r.yaw,
                    "0 for vehicle.kind = \"planar\" (θ is spread by randomize.tilt)",
                ));
            }
        }
        if self.sim.ground {
            // The vertical axis: z, or y for the planar drone.
            let up = if self.vehicle_kind() == VehicleKind::Planar { 1 } else { 2 };
            let start = self.start()?;
            let lowest = start[up] - r.position[up];
            if lowest <= self.sim.ground_z {
                let field = if self.task.kind == TaskKind::Trajectory {
                    "trajectory".to_string()
                } else {
                    format!("task.start[{up}]")
                };
                return Err(bad(
                    field,
                    format!("a start at height {}", start[up]),
                    format!(
                        "a start above sim.ground_z ({}) by more than randomize.position[{up}] ({}), or drones start crashed",
                        self.sim.ground_z, r.position[up]
                    ),
                ));
            }
        }
        Ok(())
    }

    fn check_cost_and_output(&self) -> Result<()> {
        let c = &self.cost;
        for (name, w) in [
            ("rms_error", c.rms_error),
            ("ise", c.ise),
            ("max_error", c.max_error),
            ("final_error", c.final_error),
            ("settle_time", c.settle_time),
            ("effort", c.effort),
            ("saturation", c.saturation),
            ("failure_rate", c.failure_rate),
        ] {
            finite_non_negative(&format!("cost.{name}"), w)?;
        }
        let o = &self.output;
        if o.top < 1 {
            return Err(bad("output.top", o.top, "an integer >= 1"));
        }
        if !(2..=256).contains(&o.heatmap_bins) {
            return Err(bad("output.heatmap_bins", o.heatmap_bins, "an integer in [2, 256]"));
        }
        if let Some(pairs) = &o.heatmaps {
            let dims = self.dimensions()?;
            for (k, pair) in pairs.iter().enumerate() {
                for (j, name) in pair.iter().enumerate() {
                    if !dims.iter().any(|d| d.name.to_string() == *name) {
                        return Err(bad(format!("output.heatmaps[{k}][{j}]"), name, "the name of a swept gain"));
                    }
                }
                if pair[0] == pair[1] {
                    return Err(bad(format!("output.heatmaps[{k}]"), &pair[0], "two different swept gains"));
                }
            }
        }
        Ok(())
    }

    /// Randomized drones per gain set.
    pub fn repetitions(&self) -> Result<u32> {
        let r = self.sweep.repetitions;
        if r < 1 || r > u32::MAX as i64 {
            return Err(bad("sweep.repetitions", r, "an integer >= 1"));
        }
        Ok(r as u32)
    }

    /// The swept gains, validated, in canonical order (the dimensions of the sweep).
    pub fn dimensions(&self) -> Result<Vec<Dimension>> {
        let method = self.sweep.method;
        if self.sweep.gains.is_empty() {
            return Err(bad("sweep.gains", "{}", "at least one swept gain, e.g. [sweep.gains.kp_pos]"));
        }
        let family = self.family();
        let mut dims: Vec<Dimension> = Vec::new();
        for (key, range) in &self.sweep.gains {
            let field = format!("sweep.gains.{key}");
            let name = GainName::parse_field(key, family, &field)?;
            if let Some(other) = dims.iter().find(|d| d.name.overlaps(name)) {
                return Err(bad(&field, key, format!("a gain that does not overlap sweep.gains.{}", other.name)));
            }
            dims.push(dimension(&field, name, range, method)?);
        }
        dims.sort_by_key(|d| d.name);
        if method == Method::Sobol && dims.len() > super::sample::SOBOL_MAX_DIMS {
            return Err(bad(
                "sweep.gains",
                format!("{} gains", dims.len()),
                format!("at most {} gains for method = sobol", super::sample::SOBOL_MAX_DIMS),
            ));
        }
        Ok(dims)
    }

    /// Number of gain sets.
    pub fn gain_set_count(&self) -> Result<u64> {
        self.gain_set_count_of(&self.dimensions()?)
    }

    fn gain_set_count_of(&self, dims: &[Dimension]) -> Result<u64> {
        match self.sweep.method {
            Method::Grid => {
                if self.sweep.samples.is_some() {
                    return Err(bad(
                        "sweep.samples",
                        self.sweep.samples.unwrap_or(0),
                        "no samples for method = grid (the grid's size is the product of its steps)",
                    ));
                }
                dims.iter()
                    .try_fold(1u64, |n, d| n.checked_mul(d.values.len() as u64))
                    .filter(|&n| n <= MAX_GAIN_SETS)
                    .ok_or_else(|| bad("sweep.gains", "grid", format!("at most {MAX_GAIN_SETS} grid points in all")))
            }
            m => match self.sweep.samples {
                Some(n) if n >= 1 && n as u64 <= MAX_GAIN_SETS => Ok(n as u64),
                Some(n) => Err(bad("sweep.samples", n, format!("an integer in [1, {MAX_GAIN_SETS}]"))),
                None => {
                    Err(bad("sweep.samples", "(missing)", format!("the number of gain sets for method = {}", m.name())))
                }
            },
        }
    }
}

fn dimension(field: &str, name: GainName, r: &GainRange, method: Method) -> Result<Dimension> {
    let log = r.scale == Scale::Log;
    let positive = name.group().is_input_weight();
    let check_value = |f: &str, v: f64| -> Result<()> {
        finite_non_negative(f, v)?;
        if log && v <= 0.0 {
            return Err(bad(f, v, "a number > 0 (scale = log)"));
        }
        if positive && v <= 0.0 {
            return Err(bad(f, v, "a weight > 0 (R must be positive definite)"));
        }
        Ok(())
    };
    if let Some(values) = &r.values {
        if method != Method::Grid {
            return Err(bad(
                format!("{field}.values"),
                "[...]",
                format!("min/max for method = {} (values are for grids)", method.name()),
            ));
        }
        for key in [("min", r.min.is_some()), ("max", r.max.is_some()), ("steps", r.steps.is_some())] {
            if key.1 {
                return Err(bad(format!("{field}.{}", key.0), "(given)", "either values or min/max/steps, not both"));
            }
        }
        if values.is_empty() {
            return Err(bad(format!("{field}.values"), "[]", "at least one value"));
        }
        for (k, &v) in values.iter().enumerate() {
            check_value(&format!("{field}.values[{k}]"), v)?;
        }
        let lo = values.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = values.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        return Ok(Dimension {
            name,
            values: values.iter().map(|&v| v as f32).collect(),
            min: lo,
            max: hi,
            scale: r.scale,
        });
    }
    let min = r.min.ok_or_else(|| bad(format!("{field}.min"), "(missing)", "a lower bound (or values = [...])"))?;
    let max = r.max.ok_or_else(|| bad(format!("{field}.max"), "(missing)", "an upper bound"))?;
    check_value(&format!("{field}.min"), min)?;
    check_value(&format!("{field}.max"), max)?;
    if min > max {
        return Err(bad(format!("{field}.min"), min, format!("at most max ({max})")));
    }
    let values = match (method, r.steps) {
        (Method::Grid, None) => {
            return Err(bad(format!("{field}.steps"), "(missing)", "the number of grid points (>= 1)"))
        }
        (Method::Grid, Some(n)) => {
            if n < 1 || n as u64 > MAX_GAIN_SETS {
                return Err(bad(format!("{field}.steps"), n, format!("an integer in [1, {MAX_GAIN_SETS}]")));
            }
            if n == 1 && min != max {
                return Err(bad(format!("{field}.steps"), n, "at least 2 when min != max (or values = [x])"));
            }
            let d = Dimension { name, values: Vec::new(), min, max, scale: r.scale };
            (0..n).map(|k| if n == 1 { min as f32 } else { d.at(k as f64 / (n - 1) as f64) }).collect()
        }
        (_, Some(n)) => {
            return Err(bad(
                format!("{field}.steps"),
                n,
                format!("no steps for method = {} (use sweep.samples)", method.name()),
            ))
        }
        (_, None) => Vec::new(),
    };
    Ok(Dimension { name, values, min, max, scale: r.scale })
}
