"""A PD hover policy in numpy over the collective-thrust + body-rate (CTBR) action of
`quadbatch.VecEnv`: the position error sets a desired acceleration, which gives the
collective thrust along the body z axis and body rates that tilt the drone toward it.

    python examples/python/pd_hover.py --num-envs 4096

The observation layout is the environment's `observation_names`; this policy looks up
the columns it needs by name (position error, velocity, attitude quaternion), so it works
with any observation order that includes them.
"""

from __future__ import annotations

import argparse

import numpy as np

import quadbatch

G = 9.81


def quat_to_matrix(q: np.ndarray) -> np.ndarray:
    """Rotation matrices (N, 3, 3), body to world, from quaternions (N, 4) [x, y, z, w]."""
    x, y, z, w = q[:, 0], q[:, 1], q[:, 2], q[:, 3]
    return np.stack(
        [
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], -1),
            np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], -1),
            np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], -1),
        ],
        -2,
    )


class PdHover:
    """Collective thrust + body rates from a PD law on the position error."""

    def __init__(self, names: list[str], kp: float = 4.0, kd: float = 3.0, k_att: float = 8.0):
        self.kp, self.kd, self.k_att = kp, kd, k_att
        self.err = [names.index(n) for n in ("pos_err[0]", "pos_err[1]", "pos_err[2]")]
        self.vel = [names.index(n) for n in ("vel[0]", "vel[1]", "vel[2]")]
        self.quat = [names.index(n) for n in ("quat[0]", "quat[1]", "quat[2]", "quat[3]")]

    def __call__(self, obs: np.ndarray, thrust_to_weight: float, max_rate: float) -> np.ndarray:
        err, vel, q = obs[:, self.err], obs[:, self.vel], obs[:, self.quat]
        # Desired acceleration (world), gravity compensated; err = target - position.
        acc = self.kp * err - self.kd * vel + np.array([0.0, 0.0, G])
        rot = quat_to_matrix(q)
        body_z = rot[:, :, 2]
        thrust = np.einsum("ni,ni->n", acc, body_z) / (thrust_to_weight * G)  # 0..1 of max
        # Tilt toward the desired thrust direction: rate ∝ body-frame error of z axes.
        want = acc / np.linalg.norm(acc, axis=1, keepdims=True)
        err_world = np.cross(body_z, want)
        rates = self.k_att * np.einsum("nji,nj->ni", rot, err_world)  # world -> body
        actions = np.empty((obs.shape[0], 4), dtype=np.float32)
        actions[:, 0] = 2.0 * np.clip(thrust, 0.0, 1.0) - 1.0
        actions[:, 1:] = np.clip(rates / max_rate, -1.0, 1.0)
        return actions


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--num-envs", type=int, default=4096)
    parser.add_argument("--steps", type=int, default=500)
    parser.add_argument("--thrust-to-weight", type=float, default=2.25)
    parser.add_argument("--max-rate", type=float, default=10.0, help="rad/s at action 1")
    args = parser.parse_args()

    env = quadbatch.VecEnv(args.num_envs, task="hover", action="ctbr")
    policy = PdHover(env.observation_names)
    obs, _ = env.reset(seed=0)
    total = np.zeros(args.num_envs)
    for _ in range(args.steps):
        obs, rewards, terminated, truncated, _ = env.step(policy(obs, args.thrust_to_weight, args.max_rate))
        total += rewards
    err = obs[:, policy.err]
    print(f"mean return {total.mean():.3f}; final |position error| median {np.median(np.linalg.norm(err, axis=1)):.3f} m")


if __name__ == "__main__":
    main()
