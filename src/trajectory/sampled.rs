//! Trajectories as the step reads them: piecewise polynomials in x, y, z (and optionally
//! yaw) stored as coefficient buffers, sampled at time `t` on both backends for position,
//! velocity, acceleration, jerk and snap (WGSL twin: `shaders/trajectory.wgsl`).
//!
//! Every segment stores `TRAJ_COEFFS = 9` coefficients per axis in normalized time
//! `τ = (t − t_start) / T` (degree 8 covers the rest-to-rest octic; minimum-snap segments
//! are degree 7 and leave the last coefficient zero). The `d`-th time derivative is
//! `Σ_{k≥d} c_k k!/(k−d)! τ^{k−d} / T^d`, evaluated by Horner's rule. Before the first
//! segment the trajectory is sampled at its start, after the last segment it is *held*:
//! the last position and yaw, with every derivative zero.

use super::{min_snap, octic_rest_to_rest, Boundary, MinSnapTrajectory, Polynomial};
use crate::error::{Error, Result};
use crate::math::{array_fn, Real};
use std::f64::consts::TAU;

/// Most laps of a built-in closed curve ([`Trajectory::figure8`], [`Trajectory::circle`],
/// [`Trajectory::lemniscate`]).
pub const MAX_LAPS: u32 = 16;

/// Coefficients per axis per segment (degree 8).
pub const TRAJ_COEFFS: usize = 9;

/// One polynomial segment in the layout both backends read (`#[repr(C)]`, 40 `f32`).
#[derive(Clone, Copy, Debug, PartialEq)]
#[repr(C)]
pub struct TrajSegment {
    /// Start time of the segment, simulation time (s).
    pub t_start: f32,
    /// End time of the segment (s).
    pub t_end: f32,
    /// `1 / T`, the inverse duration (1/s).
    pub inv_duration: f32,
    /// Padding (0).
    pub pad: f32,
    /// `coeffs[axis][k]`: axes x, y, z (m) and yaw (rad), normalized time.
    pub coeffs: [[f32; TRAJ_COEFFS]; 4],
}

/// Where one trajectory's segments sit in the batch's segment buffer (`#[repr(C)]`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
#[repr(C)]
pub struct TrajHeader {
    /// Index of the first segment.
    pub first: u32,
    /// Number of segments (≥ 1).
    pub count: u32,
    /// 1 if the trajectory prescribes yaw, 0 if the drone keeps its setpoint's yaw.
    pub has_yaw: u32,
    /// Padding (0).
    pub pad: u32,
}

/// A trajectory the batch can fly: polynomial segments back to back from time 0.
#[derive(Clone, Debug, PartialEq)]
pub struct Trajectory {
    segments: Vec<TrajSegment>,
    has_yaw: bool,
    duration: f64,
}

/// A sample of the reference at one instant.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TrajSample<R> {
    /// Position, world frame (m).
    pub pos: [R; 3],
    /// Velocity (m/s).
    pub vel: [R; 3],
    /// Acceleration (m/s²).
    pub acc: [R; 3],
    /// Jerk (m/s³).
    pub jerk: [R; 3],
    /// Snap (m/s⁴).
    pub snap: [R; 3],
    /// Yaw (rad).
    pub yaw: R,
    /// Yaw rate (rad/s).
    pub yaw_rate: R,
    /// Yaw acceleration (rad/s²).
    pub yaw_acc: R,
}

impl Trajectory {
    /// From polynomial segments back to back: `segments[i]` = (x, y, z polynomials of one
    /// duration, optional yaw polynomial of the same duration). Degree at most 8.
    pub fn from_polynomials(segments: &[([Polynomial; 3], Option<Polynomial>)]) -> Result<Self> {
        if segments.is_empty() {
            return Err(Error::invalid("trajectory.segments", 0, "at least one segment"));
        }
        let has_yaw = segments.iter().any(|s| s.1.is_some());
        let mut t = 0.0f64;
        let mut out = Vec::with_capacity(segments.len());
        for (i, (xyz, yaw)) in segments.iter().enumerate() {
            let dur = xyz[0].duration;
            if !(dur.is_finite() && dur > 0.0) {
                return Err(Error::invalid(format!("trajectory.segments[{i}].duration"), dur, "a finite time > 0 s"));
            }
            let polys = [Some(&xyz[0]), Some(&xyz[1]), Some(&xyz[2]), yaw.as_ref()];
            let mut coeffs = [[0.0f32; TRAJ_COEFFS]; 4];
            for (axis, p) in polys.iter().enumerate() {
                let Some(p) = p else { continue };
                if (p.duration - dur).abs() > 1e-9 * dur {
                    return Err(Error::invalid(
                        format!("trajectory.segments[{i}].axis[{axis}].duration"),
                        p.duration,
                        format!("the segment's duration {dur} s"),
                    ));
                }
                if p.coeffs.len() > TRAJ_COEFFS {
                    return Err(Error::invalid(
                        format!("trajectory.segments[{i}].axis[{axis}]"),
                        format!("{} coefficients", p.coeffs.len()),
                        format!("at most {TRAJ_COEFFS} (degree 8)"),
                    ));
                }
                for (k, &c) in p.coeffs.iter().enumerate() {
                    if !c.is_finite() {
                        return Err(Error::invalid(
                            format!("trajectory.segments[{i}].axis[{axis}].coeffs[{k}]"),
                            c,
                            "finite",
                        ));
                    }
                    coeffs[axis][k] = c as f32;
                }
            }
            out.push(TrajSegment {
                t_start: t as f32,
                t_end: (t + dur) as f32,
                inv_duration: (1.0 / dur) as f32,
                pad: 0.0,
                coeffs,
            });
            t += dur;
        }
        Ok(Trajectory { segments: out, has_yaw, duration: t })
    }

    /// A minimum-snap trajectory (no yaw: drones keep their setpoint's yaw).
    pub fn from_min_snap(traj: &MinSnapTrajectory) -> Result<Self> {
        let segs: Vec<_> = traj.segments.iter().map(|s| (s.clone(), None)).collect();
        Self::from_polynomials(&segs)
    }

    /// The rest-to-rest octic from `a` to `b` in `duration`, per axis.
    pub fn octic(a: [f64; 3], b: [f64; 3], duration: f64) -> Result<Self> {
        let p = [0, 1, 2].map(|k| octic_rest_to_rest(a[k], b[k], duration));
        let [x, y, z] = p;
        Self::from_polynomials(&[([x?, y?, z?], None)])
    }

    /// A figure-8 (lemniscate of Gerono) centred on `center` in the horizontal plane,
    /// `x = c_x + a sin φ`, `y = c_y + b sin φ cos φ`, flown `laps` times with period
    /// `period` (s) at full speed, starting and ending at rest at the centre (see
    /// the ramps below: the flight lasts `(laps + 1) · period`).
    pub fn figure8(center: [f64; 3], a: f64, b: f64, period: f64, laps: u32) -> Result<Self> {
        Self::closed_curve("figure8", center, period, laps, |phi| [a * phi.sin(), b * phi.sin() * phi.cos()])
    }

    /// A horizontal circle of `radius` about `center`, flown `laps` times with period
    /// `period` (s), starting and ending at rest at `center + (radius, 0, 0)`; lasts
    /// `(laps + 1) · period`.
    pub fn circle(center: [f64; 3], radius: f64, period: f64, laps: u32) -> Result<Self> {
        Self::closed_curve("circle", center, period, laps, |phi| [radius * phi.cos(), radius * phi.sin()])
    }

    /// A lemniscate of Bernoulli with half-width `a` about `center`,
    /// `x = a cos φ / (1 + sin² φ)`, `y = a sin φ cos φ / (1 + sin² φ)`, flown `laps`
    /// times with period `period` (s), from rest at its tip `center + (a, 0, 0)`; lasts
    /// `(laps + 1) · period`.
    pub fn lemniscate(center: [f64; 3], a: f64, period: f64, laps: u32) -> Result<Self> {
        Self::closed_curve("lemniscate", center, period, laps, |phi| {
            let d = 1.0 + phi.sin() * phi.sin();
            [a * phi.cos() / d, a * phi.sin() * phi.cos() / d]
        })
    }

    /// `laps` laps of the closed curve `f(φ)` (offset from `center`, horizontal), a lap
    /// every `period` at full speed. The phase speed ramps up smoothly from rest over the
    /// first `period` seconds and down to rest over the last (`φ̇ = ω s(t)` with `s` a
    /// smoothstep), so the whole flight lasts `(laps + 1) · period`; a minimum-snap
    /// spline with rest boundaries passes through the curve's points every
    /// `period / 16` seconds.
    fn closed_curve(name: &str, center: [f64; 3], period: f64, laps: u32, f: impl Fn(f64) -> [f64; 2]) -> Result<Self> {
        const PER_LAP: u32 = 16;
        if !(period.is_finite() && period > 0.0) {
            return Err(Error::invalid(format!("{name}.period"), period, "a finite time > 0 s"));
        }
        if laps == 0 {
            return Err(Error::invalid(format!("{name}.laps"), 0, "at least 1 lap"));
        }
        if laps > MAX_LAPS {
            return Err(Error::invalid(
                format!("{name}.laps"),
                laps,
                format!(
                    "at most {MAX_LAPS} laps (the spline through every lap is solved as one dense system, \
                     whose size grows with the square of the laps)"
                ),
            ));
        }
        let omega = TAU / period;
        let total = (laps + 1) as f64 * period;
        let ramp = |x: f64| period * (x * x * x - 0.5 * x * x * x * x); // ∫₀ˣ smoothstep · period
        let phase = |t: f64| {
            if t < period {
                omega * ramp(t / period)
            } else if t > total - period {
                TAU * laps as f64 - omega * ramp((total - t) / period)
            } else {
                omega * (0.5 * period + (t - period))
            }
        };
        let n = PER_LAP * (laps + 1);
        let waypoints: Vec<[f64; 3]> = (0..=n)
            .map(|i| {
                let [x, y] = f(phase(total * i as f64 / n as f64));
                [center[0] + x, center[1] + y, center[2]]
            })
            .collect();
        if waypoints.iter().flatten().any(|x| !x.is_finite()) {
            return Err(Error::invalid(name.to_string(), "non-finite waypoint", "finite center and size"));
        }
        let durations = vec![total / n as f64; n as usize];
        Self::from_min_snap(&min_snap(&waypoints, &durations, Boundary::Rest, Boundary::Rest)?)
    }

    /// Adds a yaw profile: for every segment a polynomial of the same duration (rad).
    pub fn with_yaw(mut self, yaw: &[Polynomial]) -> Result<Self> {
        if yaw.len() != self.segments.len() {
            return Err(Error::Length {
                field: "trajectory.yaw".into(),
                got: yaw.len(),
                expected: self.segments.len(),
            });
        }
        for (i, (seg, p)) in self.segments.iter_mut().zip(yaw).enumerate() {
            let dur = 1.0 / seg.inv_duration as f64;
            if (p.duration - dur).abs() > 1e-6 * dur || p.coeffs.len() > TRAJ_COEFFS {
                return Err(Error::invalid(
                    format!("trajectory.yaw[{i}]"),
                    format!("{} s, {} coefficients", p.duration, p.coeffs.len()),
                    format!("duration {dur} s and at most {TRAJ_COEFFS} coefficients"),
                ));
            }
            seg.coeffs[3] = [0.0; TRAJ_COEFFS];
            for (k, &c) in p.coeffs.iter().enumerate() {
                seg.coeffs[3][k] = c as f32;
            }
        }
        self.has_yaw = true;
        Ok(self)
    }

    /// The segments in device layout.
    pub fn segments(&self) -> &[TrajSegment] {
        &self.segments
    }

    /// True if the trajectory prescribes yaw.
    pub fn has_yaw(&self) -> bool {
        self.has_yaw
    }

    /// Total duration (s); the trajectory is held after it.
    pub fn duration(&self) -> f64 {
        self.duration
    }

    /// Samples the trajectory at time `t` (s) in `f32`, exactly as the step does.
    pub fn sample(&self, t: f32) -> TrajSample<f32> {
        let seg = &self.segments[find_segment(&self.segments, t)];
        sample_segment(&seg.coeffs, seg_tau(seg, t), seg.inv_duration, held_factor(seg, t))
    }
}

/// The index of the segment that time `t` falls in (the last one after the end), by
/// linear scan; `segments` is not empty.
#[inline(always)]
pub fn find_segment(segments: &[TrajSegment], t: f32) -> usize {
    let mut i = 0;
    while i + 1 < segments.len() && t >= segments[i].t_end {
        i += 1;
    }
    i
}

/// Normalized time in `seg`, clamped to `[0, 1]`.
#[inline(always)]
pub fn seg_tau(seg: &TrajSegment, t: f32) -> f32 {
    ((t - seg.t_start) * seg.inv_duration).clamp(0.0, 1.0)
}

/// 1 while `t` is before the end of `seg`, 0 once it is past (the hold).
#[inline(always)]
pub fn held_factor(seg: &TrajSegment, t: f32) -> f32 {
    if t < seg.t_end {
        1.0
    } else {
        0.0
    }
}

/// `Σ_k e_k τ^k` by Horner's rule.
#[inline(always)]
fn horner<R: Real, const N: usize>(e: [R; N], tau: R) -> R {
    let mut acc = e[N - 1];
    let mut k = N - 1;
    while k > 0 {
        k -= 1;
        acc = acc * tau + e[k];
    }
    acc
}

/// Value and first four time derivatives of `Σ c_k τ^k`, `τ = (t − t_start)/T`.
#[inline(always)]
pub fn poly_derivatives<R: Real>(c: &[R; TRAJ_COEFFS], tau: R, inv_t: R) -> [R; 5] {
    let f = |x: f64| R::splat(x);
    let p = horner(*c, tau);
    let d1 = horner(array_fn::<R, 8>(R::zero(), |k| c[k + 1] * f((k + 1) as f64)), tau);
    let d2 = horner(array_fn::<R, 7>(R::zero(), |k| c[k + 2] * f(((k + 2) * (k + 1)) as f64)), tau);
    let d3 = horner(array_fn::<R, 6>(R::zero(), |k| c[k + 3] * f(((k + 3) * (k + 2) * (k + 1)) as f64)), tau);
    let d4 = horner(array_fn::<R, 5>(R::zero(), |k| c[k + 4] * f(((k + 4) * (k + 3) * (k + 2) * (k + 1)) as f64)), tau);
    let s2 = inv_t * inv_t;
    [p, d1 * inv_t, d2 * s2, d3 * (s2 * inv_t), d4 * (s2 * s2)]
}

/// Samples one segment at normalized time `tau`; `moving` multiplies every derivative
/// (1 inside the trajectory, 0 in the hold after its end).
#[inline(always)]
pub fn sample_segment<R: Real>(c: &[[R; TRAJ_COEFFS]; 4], tau: R, inv_t: R, moving: R) -> TrajSample<R> {
    let [x, y, z, yaw]: [[R; 5]; 4] = array_fn([R::zero(); 5], |a| poly_derivatives(&c[a], tau, inv_t));
    let axes = [x, y, z];
    let d = |k: usize| array_fn(R::zero(), |a| axes[a][k] * moving);
    TrajSample {
        pos: [x[0], y[0], z[0]],
        vel: d(1),
        acc: d(2),
        jerk: d(3),
        snap: d(4),
        yaw: yaw[0],
        yaw_rate: yaw[1] * moving,
        yaw_acc: yaw[2] * moving,
    }
}

/// Position only (for the metrics at the end of a step).
#[inline(always)]
pub fn sample_position<R: Real>(c: &[[R; TRAJ_COEFFS]; 4], tau: R) -> [R; 3] {
    [horner(c[0], tau), horner(c[1], tau), horner(c[2], tau)]
}

impl TrajSegment {
    /// This segment's coefficients as one lane type (splatted).
    pub fn coeffs_as<R: Real>(&self) -> [[R; TRAJ_COEFFS]; 4] {
        self.coeffs.map(|a| a.map(|c| R::splat(c as f64)))
    }
}

#[cfg(test)]
#[allow(clippy::needless_range_loop)]
mod tests {
    use super::*;

    #[test]
    fn sampling_matches_the_host_polynomials_and_holds_at_the_end() {
        let w = [[0.0, 0.0, 1.0], [1.0, 0.5, 1.2], [0.0, 1.0, 0.8], [-0.5, 0.2, 1.0]];
        let ms = min_snap(&w, &[1.0, 1.5, 0.7], Boundary::Rest, Boundary::Rest).unwrap();
        let tr = Trajectory::from_min_snap(&ms).unwrap();
        for i in 0..64 {
            let t = i as f64 * ms.duration() / 64.0;
            let s = tr.sample(t as f32);
            let got = [s.pos, s.vel, s.acc, s.jerk, s.snap];
            for (d, g) in got.iter().enumerate() {
                let want = ms.eval(t, d);
                let scale = [1.0, 1.0, 10.0, 100.0, 1000.0][d];
                for k in 0..3 {
                    assert!(
                        (g[k] as f64 - want[k]).abs() < 2e-5 * scale,
                        "t {t} d {d} axis {k}: {} vs {}",
                        g[k],
                        want[k]
                    );
                }
            }
        }
        let end = tr.sample(10.0);
        assert_eq!(end.vel, [0.0; 3]);
        assert_eq!(end.snap, [0.0; 3]);
        for k in 0..3 {
            assert!((end.pos[k] as f64 - w[3][k]).abs() < 1e-6);
        }
    }

    #[test]
    fn lanes_sampling_is_bit_identical_to_scalar() {
        use crate::math::Lanes;
        let tr = Trajectory::figure8([0.0, 0.0, 1.0], 1.0, 0.5, 4.0, 1).unwrap();
        let seg = &tr.segments()[3];
        let tau = seg_tau(seg, 0.8);
        let s = sample_segment(&seg.coeffs, tau, seg.inv_duration, 1.0);
        let l = sample_segment(
            &seg.coeffs_as::<Lanes>(),
            Lanes::splat(tau as f64),
            Lanes::splat(seg.inv_duration as f64),
            Lanes::one(),
        );
        assert_eq!(l.snap[1].0[5].to_bits(), s.snap[1].to_bits());
        assert_eq!(l.pos[0].0[0].to_bits(), s.pos[0].to_bits());
    }

    #[test]
    fn builtin_curves_pass_their_waypoints() {
        let f8 = Trajectory::figure8([1.0, 2.0, 1.5], 1.0, 0.6, 8.0, 2).unwrap();
        assert!((f8.duration() - 24.0).abs() < 1e-9);
        // After the 8 s ramp (phase π), a quarter lap at full speed: φ = 3π/2 → (−a, 0).
        let s = f8.sample(10.0);
        assert!((s.pos[0] - 0.0).abs() < 1e-5 && (s.pos[1] - 2.0).abs() < 1e-5 && (s.pos[2] - 1.5).abs() < 1e-6);
        let v = (s.vel[0].powi(2) + s.vel[1].powi(2)).sqrt();
        assert!((v - 0.6 * std::f32::consts::TAU / 8.0).abs() < 1e-3, "speed {v}"); // |d/dt (a sin φ, b sin φ cos φ)| at φ = 3π/2
        let end = f8.sample(24.0);
        assert!((end.pos[0] - 1.0).abs() < 1e-5 && (end.pos[1] - 2.0).abs() < 1e-5 && end.vel == [0.0; 3]);
        let c = Trajectory::circle([0.0; 3], 2.0, 4.0, 2).unwrap();
        let s = c.sample(5.0); // the 4 s ramp covers half a lap, then a quarter: φ = 3π/2
        assert!(s.pos[0].abs() < 1e-4 && (s.pos[1] + 2.0).abs() < 1e-4, "{:?}", s.pos);
        let l = Trajectory::lemniscate([0.0; 3], 1.0, 4.0, 1).unwrap();
        assert!((l.sample(0.0).pos[0] - 1.0).abs() < 1e-6);
        assert!(Trajectory::circle([0.0; 3], 1.0, 0.0, 1).is_err());
        assert!(Trajectory::figure8([0.0; 3], 1.0, 1.0, 1.0, 0).is_err());
    }
}
