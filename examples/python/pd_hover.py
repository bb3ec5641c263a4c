"""A PD hover policy in numpy over the collective-thrust + body-rate (CTBR) action of
`quadbatch.VecEnv`: the position error sets a desired acceleration, which gives the
collective thrust along the body z axis and body rates that turn the body z axis toward
it.

    python examples/python/pd_hover.py --num-envs 4096

The policy looks up the observation columns it needs by name (`ex ey ez`: position minus
target, `vx vy vz`, `R00 … R22`: the body-to-world rotation, row-major), and maps its
commands to actions the way the environment maps actions back: collective acceleration
`c = (a0 + 1)/2 · 4 T_max / m` and body rates `a_k · limits.rates[k]`.
"""

from __future__ import annotations

import argparse

import numpy as np

import quadbatch

G = 9.81
#: Crazyflie: 4 T_max / m = 2.25 g (the preset's thrust-to-weight ratio).
MAX_ACCEL = 2.25 * G


class PdHover:
    """Collective thrust + body rates from a PD law on the position error."""

    def __init__(
        self,
        names: list[str],
        rate_limits: list[float],
        kp: float = 6.0,
        kd: float = 4.0,
        k_att: float = 6.0,
    ):
        self.kp, self.kd, self.k_att = kp, kd, k_att
        self.rate_limits = np.asarray(rate_limits, dtype=np.float64)
        self.err = [names.index(n) for n in ("ex", "ey", "ez")]
        self.vel = [names.index(n) for n in ("vx", "vy", "vz")]
        self.rot = [names.index(f"R{i}{j}") for i in range(3) for j in range(3)]

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        err, vel = obs[:, self.err], obs[:, self.vel]
        rot = obs[:, self.rot].reshape(-1, 3, 3)  # body -> world
        # Desired acceleration (world), gravity compensated.
        acc = -self.kp * err - self.kd * vel + np.array([0.0, 0.0, G])
        body_z = rot[:, :, 2]
        collective = np.einsum("ni,ni->n", acc, body_z)
        # Turn body z toward the desired thrust direction: the error axis in the body frame.
        want = acc / np.linalg.norm(acc, axis=1, keepdims=True)
        axis_body = np.einsum("nji,nj->ni", rot, np.cross(body_z, want))
        rates = self.k_att * axis_body
        rates[:, 2] = 0.0  # hold yaw rate at zero
        actions = np.empty((obs.shape[0], 4), dtype=np.float32)
        actions[:, 0] = np.clip(2.0 * collective / MAX_ACCEL - 1.0, -1.0, 1.0)
        actions[:, 1:] = np.clip(rates / self.rate_limits, -1.0, 1.0)
        return actions


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--num-envs", type=int, default=4096)
    parser.add_argument("--steps", type=int, default=499)
    args = parser.parse_args()

    env = quadbatch.VecEnv(args.num_envs, task="hover", action="ctbr")
    policy = PdHover(env.observation_names, env.config["limits"]["rates"])
    obs, _ = env.reset(seed=0)
    total = np.zeros(args.num_envs)
    ended = np.zeros(args.num_envs, dtype=bool)
    for _ in range(args.steps):
        obs, rewards, terminated, truncated, _ = env.step(policy(obs))
        total += np.where(ended, 0.0, rewards)
        ended |= terminated
    dist = np.linalg.norm(obs[:, policy.err], axis=1)
    print(
        f"mean return {total.mean():.2f} over {args.steps} steps; "
        f"{ended.mean():.1%} terminated; final position error median {np.median(dist):.3f} m, "
        f"p90 {np.quantile(dist, 0.9):.3f} m"
    )


if __name__ == "__main__":
    main()
