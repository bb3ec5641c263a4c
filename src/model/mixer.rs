//! Actuation (mixer) matrix `B` built from rotor positions and spin
//! directions, and its inverse for allocation.
//!
//! A rotor at body position `(x, y)` pushing `T_i` along body +z produces the torque
//! `r × F = (y T_i, −x T_i, 0)`; its drag reaction on the body is `−s_i k_τ T_i` about z,
//! with `s_i = +1` for a rotor spinning counter-clockwise seen from above. So the column
//! of rotor `i` is `[1, y_i, −x_i, −s_i k_τ]ᵀ`. With rotors at `(d,0), (0,d), (−d,0),
//! (0,−d)` spinning CW, CCW, CW, CCW this is the usual "+" matrix (`docs/model.md`).

use crate::error::{Error, Result};
use serde::{Deserialize, Serialize};

/// Direction a rotor spins, seen from above (looking down the body −z axis).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Spin {
    /// Counter-clockwise: the body feels a yaw torque `−k_τ T` (clockwise).
    Ccw,
    /// Clockwise: the body feels a yaw torque `+k_τ T`.
    Cw,
}

impl Spin {
    /// Sign of the yaw torque this rotor's drag puts on the body, per unit `k_τ T`.
    pub fn yaw_sign(self) -> f64 {
        match self {
            Spin::Ccw => -1.0,
            Spin::Cw => 1.0,
        }
    }
}

/// Standard four-rotor layouts.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum RotorLayout {
    /// "+" layout: rotor 1 front (+x), 2 left (+y), 3 back, 4 right;
    /// rotors 1 and 3 spin clockwise.
    Plus,
    /// "X" layout of the Crazyflie 2.x: rotor 1 front-right, then clockwise seen from above
    /// (2 back-right, 3 back-left, 4 front-left); rotors 1 and 3 spin counter-clockwise.
    X,
}

impl RotorLayout {
    /// Rotor positions `(x, y)` in the body frame (m) and spins, for arm length `arm`
    /// (m, centre to rotor axis).
    pub fn rotors(self, arm: f32) -> [([f32; 2], Spin); 4] {
        match self {
            RotorLayout::Plus => {
                [([arm, 0.0], Spin::Cw), ([0.0, arm], Spin::Ccw), ([-arm, 0.0], Spin::Cw), ([0.0, -arm], Spin::Ccw)]
            }
            RotorLayout::X => {
                let a = arm * std::f32::consts::FRAC_1_SQRT_2;
                [([a, -a], Spin::Ccw), ([-a, -a], Spin::Cw), ([-a, a], Spin::Ccw), ([a, a], Spin::Cw)]
            }
        }
    }
}

/// The actuation matrix `B` mapping rotor thrusts to `[T, τx, τy, τz]`, and its inverse.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Mixer {
    /// `B`, row-major: `wrench = B · thrusts`.
    pub matrix: [[f64; 4]; 4],
    /// `B⁻¹`, row-major: `thrusts = B⁻¹ · wrench`.
    pub inverse: [[f64; 4]; 4],
}

impl Mixer {
    /// Builds `B` from rotor positions (body `x, y`, m), spins and the thrust-to-torque
    /// ratio `k_tau` (m), and inverts it. `field` names the parameters in the error.
    pub fn new(rotors: &[([f32; 2], Spin); 4], k_tau: f32, field: &str) -> Result<Self> {
        let mut b = [[0.0f64; 4]; 4];
        for (i, (pos, spin)) in rotors.iter().enumerate() {
            b[0][i] = 1.0;
            b[1][i] = pos[1] as f64;
            b[2][i] = -(pos[0] as f64);
            b[3][i] = spin.yaw_sign() * k_tau as f64;
        }
        let (inverse, det) = invert4(&b);
        // Scale-aware singularity test: compare |det| with the product of row norms.
        let scale: f64 = b.iter().map(|r| r.iter().map(|x| x * x).sum::<f64>().sqrt()).product();
        match inverse {
            Some(inv) if det.abs() > 1e-9 * scale => Ok(Mixer { matrix: b, inverse: inv }),
            _ => Err(Error::SingularMixer { field: field.to_string(), det }),
        }
    }

    /// `B · thrusts`: the wrench `[T, τx, τy, τz]` of the given rotor thrusts.
    pub fn wrench(&self, thrusts: [f64; 4]) -> [f64; 4] {
        mat_vec(&self.matrix, thrusts)
    }

    /// `B⁻¹ · wrench`: rotor thrusts for a wrench, before clamping.
    pub fn allocate(&self, wrench: [f64; 4]) -> [f64; 4] {
        mat_vec(&self.inverse, wrench)
    }
}

fn mat_vec(m: &[[f64; 4]; 4], v: [f64; 4]) -> [f64; 4] {
    std::array::from_fn(|r| (0..4).map(|c| m[r][c] * v[c]).sum())
}

/// Gauss–Jordan inversion with partial pivoting; returns the inverse (None if a pivot is
/// exactly zero) and the determinant.
fn invert4(m: &[[f64; 4]; 4]) -> (Option<[[f64; 4]; 4]>, f64) {
    let mut a = *m;
    let mut inv = [[0.0; 4]; 4];
    for (i, row) in inv.iter_mut().enumerate() {
        row[i] = 1.0;
    }
    let mut det = 1.0;
    for col in 0..4 {
        let pivot = (col..4).max_by(|&r, &s| a[r][col].abs().total_cmp(&a[s][col].abs())).unwrap_or(col);
        if a[pivot][col] == 0.0 {
            return (None, 0.0);
        }
        if pivot != col {
            a.swap(pivot, col);
            inv.swap(pivot, col);
            det = -det;
        }
        let p = a[col][col];
        det *= p;
        for c in 0..4 {
            a[col][c] /= p;
            inv[col][c] /= p;
        }
        for r in 0..4 {
            if r != col {
                let f = a[r][col];
                for c in 0..4 {
                    a[r][c] -= f * a[col][c];
                    inv[r][c] -= f * inv[col][c];
                }
            }
        }
    }
    (Some(inv), det)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn plus_layout_is_the_notes_matrix() {
        let (d, k) = (0.17f32, 0.016f32);
        let m = Mixer::new(&RotorLayout::Plus.rotors(d), k, "p").unwrap();
        let (d, k) = (d as f64, k as f64);
        let notes = [[1.0, 1.0, 1.0, 1.0], [0.0, d, 0.0, -d], [-d, 0.0, d, 0.0], [k, -k, k, -k]];
        for (r, (row, expect)) in m.matrix.iter().zip(&notes).enumerate() {
            for (c, (b, e)) in row.iter().zip(expect).enumerate() {
                assert!((b - e).abs() < 1e-7, "B[{r}][{c}]");
            }
        }
    }

    #[test]
    fn coincident_rotors_are_singular() {
        let rotors = [([0.1, 0.0], Spin::Cw); 4];
        assert!(matches!(Mixer::new(&rotors, 0.01, "params"), Err(Error::SingularMixer { .. })));
    }
}
