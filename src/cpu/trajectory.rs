//! Trajectory sampling for a lane group of drones at a time, shared by the quadrotor and planar
//! kernels: one shared trajectory (sampled once in `f32` and broadcast) or one per drone
//! (segment found per lane, coefficients gathered; same arithmetic, same bits).
//!
//! Within one group's run the sample times never decrease (reference at `t_k` on
//! control steps, metrics position at `t_{k+1}`), so each lane keeps a cursor on its
//! current segment and the search resumes there: the segment found is the one a scan
//! from the start would find (every segment before the cursor ended before an earlier
//! time), but a step costs O(1) segments instead of O(segments).

use crate::math::{array_fn, LaneIndex, LaneMask, Lanes, Real, LANES};
use crate::trajectory::{
    held_factor, sample_position, sample_segment, seg_tau, TrajHeader, TrajSample, TrajSegment, TRAJ_COEFFS,
};

/// The trajectories of one group of `W` drones, with per-lane segment cursors.
// Built once per lane group and kept on the stack: no reason to box the larger variant.
#[allow(clippy::large_enum_variant)]
pub(crate) enum LaneTrajectory<'a, const W: usize> {
    /// All drones fly the same trajectory.
    Shared { segments: &'a [TrajSegment], has_yaw: bool, cursor: usize },
    /// Each lane flies its own.
    PerDrone { segments: [&'a [TrajSegment]; W], has_yaw: LaneMask<W>, cursor: [usize; W] },
}

/// A sample of a group's trajectories: scalar when shared, per lane otherwise.
// A temporary on the stack of the step loop: no reason to box the larger variant.
#[allow(clippy::large_enum_variant)]
pub enum LaneSample<const W: usize = LANES> {
    /// The shared trajectory's sample and whether it has a yaw profile.
    Shared(TrajSample<f32>, bool),
    /// One sample per lane and which lanes have a yaw profile.
    PerDrone(TrajSample<Lanes<W>>, LaneMask<W>),
}

impl<const W: usize> LaneSample<W> {
    /// The sample as [`Lanes`] (a shared sample broadcast).
    #[inline(always)]
    pub(crate) fn lanes(&self) -> TrajSample<Lanes<W>> {
        match self {
            LaneSample::Shared(s, _) => splat_sample(s),
            LaneSample::PerDrone(s, _) => *s,
        }
    }
}

/// The index of the segment that time `t` falls in, scanning forward from `from`.
#[inline(always)]
fn find_from(segments: &[TrajSegment], t: f32, from: usize) -> usize {
    let mut i = from;
    while i + 1 < segments.len() && t >= segments[i].t_end {
        i += 1;
    }
    i
}

impl<'a, const W: usize> LaneTrajectory<'a, W> {
    /// The trajectories of the `W` drones from global index `start` (one header: all
    /// share it; else one per drone, lanes past the end repeating the last). `headers`
    /// is not empty.
    pub(crate) fn new(headers: &[TrajHeader], segments: &'a [TrajSegment], start: usize) -> Self {
        let idx = LaneIndex::<W>::new(start, headers.len());
        let slice = |h: &TrajHeader| &segments[h.first as usize..(h.first + h.count) as usize];
        if idx.shared {
            LaneTrajectory::Shared { segments: slice(&headers[0]), has_yaw: headers[0].has_yaw != 0, cursor: 0 }
        } else {
            let h = |l: usize| &headers[idx.index[l]];
            LaneTrajectory::PerDrone {
                segments: std::array::from_fn(|l| slice(h(l))),
                has_yaw: LaneMask(std::array::from_fn(|l| h(l).has_yaw != 0)),
                cursor: [0; W],
            }
        }
    }

    /// The segment of each lane at time `t` (advancing the cursors).
    #[inline(always)]
    fn lane_segments(segments: &[&'a [TrajSegment]; W], cursor: &mut [usize; W], t: f32) -> [&'a TrajSegment; W] {
        std::array::from_fn(|l| {
            cursor[l] = find_from(segments[l], t, cursor[l]);
            &segments[l][cursor[l]]
        })
    }

    /// Position through snap (and yaw) at time `t`; `t` must not be earlier than the
    /// last time sampled.
    #[inline(always)]
    pub(crate) fn sample(&mut self, t: f32) -> LaneSample<W> {
        match self {
            LaneTrajectory::Shared { segments, has_yaw, cursor } => {
                *cursor = find_from(segments, t, *cursor);
                let seg = &segments[*cursor];
                let s = sample_segment(&seg.coeffs, seg_tau(seg, t), seg.inv_duration, held_factor(seg, t));
                LaneSample::Shared(s, *has_yaw)
            }
            LaneTrajectory::PerDrone { segments, has_yaw, cursor } => {
                let segs = Self::lane_segments(segments, cursor, t);
                let coeffs = gather_coeffs(&segs);
                let tau = Lanes::from_fn(|l| seg_tau(segs[l], t));
                let inv = Lanes::from_fn(|l| segs[l].inv_duration);
                let moving = Lanes::from_fn(|l| held_factor(segs[l], t));
                LaneSample::PerDrone(sample_segment(&coeffs, tau, inv, moving), *has_yaw)
            }
        }
    }

    /// The reference position at time `t` (same ordering rule as [`Self::sample`]).
    #[inline(always)]
    pub(crate) fn position(&mut self, t: f32) -> [Lanes<W>; 3] {
        match self {
            LaneTrajectory::Shared { segments, cursor, .. } => {
                *cursor = find_from(segments, t, *cursor);
                let seg = &segments[*cursor];
                let p = sample_position(&seg.coeffs, seg_tau(seg, t));
                array_fn(Lanes::zero(), |a| Lanes::splat(p[a] as f64))
            }
            LaneTrajectory::PerDrone { segments, cursor, .. } => {
                let segs = Self::lane_segments(segments, cursor, t);
                let tau = Lanes::from_fn(|l| seg_tau(segs[l], t));
                sample_position(&gather_coeffs(&segs), tau)
            }
        }
    }
}

/// The coefficients of `W` segments, one per lane.
#[inline(always)]
fn gather_coeffs<const W: usize>(segs: &[&TrajSegment; W]) -> [[Lanes<W>; TRAJ_COEFFS]; 4] {
    array_fn([Lanes::zero(); TRAJ_COEFFS], |a| array_fn(Lanes::zero(), |k| Lanes::from_fn(|l| segs[l].coeffs[a][k])))
}

/// A scalar sample broadcast to every lane.
#[inline(always)]
fn splat_sample<const W: usize>(s: &TrajSample<f32>) -> TrajSample<Lanes<W>> {
    let v = |a: [f32; 3]| array_fn(Lanes::zero(), |k| Lanes::splat(a[k] as f64));
    let x = |x: f32| Lanes::splat(x as f64);
    TrajSample {
        pos: v(s.pos),
        vel: v(s.vel),
        acc: v(s.acc),
        jerk: v(s.jerk),
        snap: v(s.snap),
        yaw: x(s.yaw),
        yaw_rate: x(s.yaw_rate),
        yaw_acc: x(s.yaw_acc),
    }
}
