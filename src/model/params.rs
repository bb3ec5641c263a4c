//! Physical parameters of a quadrotor ([`QuadParams`]) and constant disturbances.

use super::mixer::{Mixer, RotorLayout, Spin};
use crate::error::{check_finite, check_non_negative, check_positive, Error, Result};
use serde::{Deserialize, Serialize};

/// One rotor: where it sits and which way it spins.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Rotor {
    /// Rotor axis position in the body x–y plane (m), body frame (x forward, y left).
    pub position: [f32; 2],
    /// Spin direction seen from above.
    pub spin: Spin,
}

/// Physical parameters of one quadrotor (never part of the state).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct QuadParams {
    /// Mass (kg).
    pub mass: f32,
    /// Principal moments of inertia about body x, y, z (kg·m²).
    pub inertia: [f32; 3],
    /// The four rotors (positions in m, body frame).
    pub rotors: [Rotor; 4],
    /// Thrust coefficient `k_f` in `T = k_f n²` (N·s²/rad², rotor speed `n` in rad/s).
    pub thrust_coeff: f32,
    /// Thrust-to-torque ratio `k_τ` in `τ = k_τ T` (m).
    pub torque_ratio: f32,
    /// Smallest thrust one rotor can produce (N).
    pub thrust_min: f32,
    /// Largest thrust one rotor can produce (N).
    pub thrust_max: f32,
    /// Time constant of the rotor speed lag when spinning up (s); 0 = no lag.
    pub tau_up: f32,
    /// Time constant of the rotor speed lag when spinning down (s); 0 = no lag.
    pub tau_down: f32,
    /// Linear drag coefficients along body x, y, z (N·s/m): `f_body = −c ∘ (Rᵀ v)`.
    pub drag: [f32; 3],
}

impl QuadParams {
    /// Places the rotors in a standard layout with arm length `arm` (m).
    pub fn with_layout(mut self, layout: RotorLayout, arm: f32) -> Self {
        self.rotors = layout.rotors(arm).map(|(position, spin)| Rotor { position, spin });
        self
    }

    /// Thrust of one rotor at hover (N): `m g / 4`.
    pub fn hover_thrust_per_rotor(&self) -> f32 {
        self.mass * super::GRAVITY as f32 / 4.0
    }

    /// The actuation matrix of these rotors.
    pub fn mixer(&self) -> Result<Mixer> {
        self.mixer_named("params")
    }

    pub(crate) fn mixer_named(&self, field: &str) -> Result<Mixer> {
        let rotors = self.rotors.map(|r| (r.position, r.spin));
        Mixer::new(&rotors, self.torque_ratio, field)
    }

    /// Checks every field; `field` prefixes the names in the error (e.g. `params[3]`).
    pub fn validate(&self, field: &str) -> Result<()> {
        check_positive(format_args!("{field}.mass"), self.mass)?;
        for (k, &j) in self.inertia.iter().enumerate() {
            check_positive(format_args!("{field}.inertia[{k}]"), j)?;
        }
        let [a, b, c] = self.inertia;
        // Principal moments of a real body satisfy the triangle inequality.
        for (k, (x, y, z)) in [(a, b, c), (b, c, a), (c, a, b)].into_iter().enumerate() {
            if x + y < z * (1.0 - 1e-6) {
                return Err(Error::invalid(
                    format!("{field}.inertia[{}]", (k + 2) % 3),
                    z,
                    format!("at most the sum of the other two principal moments ({})", x + y),
                ));
            }
        }
        for (i, r) in self.rotors.iter().enumerate() {
            check_finite(format_args!("{field}.rotors[{i}].position[0]"), r.position[0])?;
            check_finite(format_args!("{field}.rotors[{i}].position[1]"), r.position[1])?;
        }
        check_positive(format_args!("{field}.thrust_coeff"), self.thrust_coeff)?;
        check_non_negative(format_args!("{field}.torque_ratio"), self.torque_ratio)?;
        check_non_negative(format_args!("{field}.thrust_min"), self.thrust_min)?;
        check_positive(format_args!("{field}.thrust_max"), self.thrust_max)?;
        if self.thrust_max <= self.thrust_min {
            return Err(Error::invalid(
                format!("{field}.thrust_max"),
                self.thrust_max,
                format!("greater than thrust_min ({})", self.thrust_min),
            ));
        }
        check_non_negative(format_args!("{field}.tau_up"), self.tau_up)?;
        check_non_negative(format_args!("{field}.tau_down"), self.tau_down)?;
        for (k, &d) in self.drag.iter().enumerate() {
            check_non_negative(format_args!("{field}.drag[{k}]"), d)?;
        }
        self.mixer_named(field)?;
        Ok(())
    }
}

/// Constant external disturbance acting on one drone (e.g. steady wind).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Disturbance {
    /// Force in the world frame (N).
    pub force: [f32; 3],
    /// Torque in the body frame (N·m).
    pub torque: [f32; 3],
}

impl Disturbance {
    /// Checks that every component is finite.
    pub fn validate(&self, field: &str) -> Result<()> {
        for k in 0..3 {
            check_finite(format_args!("{field}.force[{k}]"), self.force[k])?;
            check_finite(format_args!("{field}.torque[{k}]"), self.torque[k])?;
        }
        Ok(())
    }
}
