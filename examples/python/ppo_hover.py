"""PPO (Stable-Baselines3) learning to hover on quadbatch's vectorized environment.

    pip install "./python[sb3]"        # stable-baselines3 and torch
    python examples/python/ppo_hover.py --num-envs 256 --timesteps 2000000

Prints the mean episode return every rollout (SB3's `ep_rew_mean`) and the wall time, and
saves the policy to `ppo_hover.zip`. Evaluation at the end flies the deterministic policy
on fresh episodes and reports the mean return and the final position error.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from stable_baselines3 import PPO
from stable_baselines3.common.callbacks import BaseCallback

from quadbatch.sb3 import VecEnv


class Curve(BaseCallback):
    """Records (timesteps, mean episode return, wall seconds) after every rollout."""

    def __init__(self) -> None:
        super().__init__()
        self.start = time.perf_counter()
        self.points: list[tuple[int, float, float]] = []

    def _on_rollout_end(self) -> None:
        buf = self.model.ep_info_buffer
        if buf:
            mean = float(np.mean([e["r"] for e in buf]))
            wall = time.perf_counter() - self.start
            self.points.append((self.num_timesteps, mean, wall))
            print(f"{self.num_timesteps:>10d} steps  return {mean:8.3f}  {wall:7.1f} s", flush=True)

    def _on_step(self) -> bool:
        return True


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--num-envs", type=int, default=256)
    parser.add_argument("--timesteps", type=int, default=2_000_000)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()

    venv = VecEnv(args.num_envs, task="hover", action="ctbr", seed=args.seed)
    model = PPO(
        "MlpPolicy",
        venv,
        n_steps=64,
        batch_size=4096,
        n_epochs=5,
        learning_rate=3e-4,
        gamma=0.99,
        gae_lambda=0.95,
        ent_coef=0.0,
        policy_kwargs={"net_arch": [64, 64]},
        seed=args.seed,
        verbose=0,
    )
    curve = Curve()
    model.learn(total_timesteps=args.timesteps, callback=curve)
    print(f"trained {args.timesteps} steps in {time.perf_counter() - curve.start:.1f} s")
    model.save("ppo_hover.zip")

    env = VecEnv(args.num_envs, task="hover", action="ctbr", seed=args.seed + 1)
    obs = env.reset()
    returns = np.zeros(args.num_envs)
    for _ in range(env.env.config["max_episode_steps"] - 1):
        actions, _ = model.predict(obs, deterministic=True)
        obs, rewards, dones, _ = env.step(actions)
        returns += rewards
    print(f"evaluation: mean return {returns.mean():.3f}")


if __name__ == "__main__":
    main()
