//! Gymnasium's autoreset modes over a scripted episode: the step at which each flag
//! rises, what the next step returns, and the kept final observation, at N = 1 and
//! N = 4, for the quadrotor and the planar drone (one table, one generic test).

use quadbatch::env::{
    hover_collective_action, planar_hover_collective_action, ActionMode, AutoReset, EndReason, Env, EnvConfig,
    EnvVehicle, PlanarEnvConfig, PlanarVecEnv, VecEnv,
};
use quadbatch::{Planar, Quadrotor};

#[derive(Clone, Copy, Debug, PartialEq)]
enum Expect {
    /// A normal step: no flag, a non-zero reward, no final observation.
    Run,
    /// The episode ends (truncated) and the observation is its last one.
    End,
    /// The episode ends (truncated); the observation starts episode `k`, `final_obs`
    /// holds the last one of the ended episode.
    EndReset(u32),
    /// The first observation of episode `k`, reward 0, no flags.
    Reset(u32),
    /// Held where it ended: the same observation, reward 0, truncated again.
    Held,
    /// The caller resets with a mask before this step, which is then a normal step.
    MaskThenRun,
}
use Expect::*;

/// max_episode_steps = 3; step numbers from 1.
const TIMELINES: [(AutoReset, [Expect; 7]); 3] = [
    (AutoReset::NextStep, [Run, Run, End, Reset(1), Run, Run, End]),
    (AutoReset::SameStep, [Run, Run, EndReset(1), Run, Run, EndReset(2), Run]),
    (AutoReset::Disabled, [Run, Run, End, Held, Held, MaskThenRun, Run]),
];

/// One vehicle's env for the timelines: its config with the autoreset mode, episodes of
/// 3 steps and seed 3, and its hover action.
trait Timeline: EnvVehicle {
    fn config(mode: AutoReset) -> Self::Config;
    fn hover(env: &Env<Self>) -> Vec<f32>;
}

impl Timeline for Quadrotor {
    fn config(mode: AutoReset) -> EnvConfig {
        EnvConfig { autoreset: mode, max_episode_steps: 3, seed: 3, ..EnvConfig::default() }
    }
    fn hover(env: &VecEnv) -> Vec<f32> {
        let c = hover_collective_action(&env.sim().batch().models()[0]);
        (0..env.num_envs()).flat_map(|_| [c, 0.0, 0.0, 0.0]).collect()
    }
}

impl Timeline for Planar {
    fn config(mode: AutoReset) -> PlanarEnvConfig {
        PlanarEnvConfig { autoreset: mode, max_episode_steps: 3, seed: 3, ..PlanarEnvConfig::default() }
    }
    fn hover(env: &PlanarVecEnv) -> Vec<f32> {
        let c = planar_hover_collective_action(&env.sim().models()[0]);
        (0..env.num_envs()).flat_map(|_| [c, 0.0]).collect()
    }
}

/// The first observation of episode `k` for every drone, from a twin env.
fn reset_obs<V: Timeline>(n: usize, mode: AutoReset, k: u32) -> Vec<f32> {
    let mut twin = Env::<V>::new(n, V::config(mode)).expect("twin");
    let mut obs = twin.reset(Some(3), None).expect("reset");
    for _ in 0..k {
        obs = twin.reset(None, None).expect("reset");
    }
    obs
}

#[test]
fn autoreset_timelines_match_gymnasium() {
    timelines::<Quadrotor>("quadrotor");
    timelines::<Planar>("planar");
}

fn timelines<V: Timeline>(vehicle: &str) {
    for n in [1, 4] {
        for (mode, timeline) in TIMELINES {
            let mut env = Env::<V>::new(n, V::config(mode)).expect("env");
            let d = env.obs_dim();
            let mut last_obs = env.reset(Some(3), None).expect("reset");
            let mut returns = vec![0.0f32; n];
            for (s, &expect) in timeline.iter().enumerate() {
                let what = format!("{vehicle}, N = {n}, {mode:?}, step {}: {expect:?}", s + 1);
                if expect == MaskThenRun {
                    let obs = env.reset(None, Some(&vec![true; n])).expect("masked reset");
                    assert_eq!(obs, reset_obs::<V>(n, mode, 1), "{what}: masked reset");
                    returns.fill(0.0);
                }
                let r = env.step(&V::hover(&env)).expect("step");
                for i in 0..n {
                    let row = &r.obs[i * d..(i + 1) * d];
                    let last = &last_obs[i * d..(i + 1) * d];
                    match expect {
                        Run | MaskThenRun => {
                            assert!(!r.terminated[i] && !r.truncated[i] && !r.has_final_obs[i], "{what}");
                            assert!(r.reward[i] != 0.0 && r.reward[i].is_finite(), "{what}: reward {}", r.reward[i]);
                            assert_ne!(row, last, "{what}: the drone did not move");
                            returns[i] += r.reward[i];
                        }
                        End | EndReset(_) => {
                            assert!(r.truncated[i] && !r.terminated[i], "{what}");
                            assert_eq!(r.reason[i], EndReason::TimeLimit as u8, "{what}");
                            assert_eq!(r.episode_length[i], 3, "{what}");
                            returns[i] += r.reward[i];
                            assert!((r.episode_return[i] - returns[i]).abs() < 1e-5, "{what}: return");
                            returns[i] = 0.0;
                        }
                        Reset(_) => {
                            assert!(!r.terminated[i] && !r.truncated[i] && !r.has_final_obs[i], "{what}");
                            assert_eq!(r.reward[i], 0.0, "{what}");
                        }
                        Held => {
                            assert!(r.truncated[i] && !r.terminated[i], "{what}");
                            assert_eq!(r.reward[i], 0.0, "{what}");
                            assert_eq!(row, last, "{what}: a held drone moved");
                        }
                    }
                    match expect {
                        End => assert!(!r.has_final_obs[i], "{what}: next-step/disabled keep no final_obs"),
                        EndReset(_) => {
                            assert!(r.has_final_obs[i], "{what}");
                            assert_ne!(&r.final_obs[i * d..(i + 1) * d], row, "{what}: final obs is the reset obs");
                        }
                        _ => {}
                    }
                }
                if let Reset(k) | EndReset(k) = expect {
                    assert_eq!(r.obs, reset_obs::<V>(n, mode, k), "{what}: not episode {k}'s first observation");
                }
                if expect == End {
                    assert_ne!(r.obs, reset_obs::<V>(n, mode, 1), "{what}: reset too early");
                }
                last_obs = r.obs;
            }
        }
    }
}

/// A crash terminates (not truncates), costs the crash penalty, and the next step
/// (next-step mode) starts a new episode.
#[test]
fn a_crash_terminates_and_the_next_step_resets() {
    let config = EnvConfig { action: ActionMode::RotorThrusts, max_episode_steps: 400, ..EnvConfig::default() };
    let mut env = VecEnv::new(2, config).expect("env");
    let off = vec![-1.0f32; 8];
    let mut ended_at = None;
    for s in 0..200 {
        let r = env.step(&off).expect("step");
        if let Some(e) = ended_at {
            assert_eq!(s, e + 1);
            assert!(!r.terminated[0] && r.reward[0] == 0.0, "the step after the crash is a reset");
            assert_eq!(env.episode_steps(0), 0);
            assert_eq!(env.episodes_started(0), 2);
            return;
        }
        if r.terminated[0] {
            assert!(!r.truncated[0]);
            assert_eq!(r.reason[0], EndReason::Crashed as u8);
            assert!(r.reward[0] < -8.0, "crash penalty missing: {}", r.reward[0]);
            let z = env.sim().state().pos[2][0];
            assert!(z < 0.0, "crashed above the ground: z = {z}");
            ended_at = Some(s);
        } else {
            assert!(r.reward[0] > -8.0);
        }
    }
    panic!("the drone with its rotors at minimum thrust never crashed");
}
