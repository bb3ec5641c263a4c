"""Random-policy rollout of `quadbatch/Hover-v0`: uniform actions in [-1, 1], episode
statistics printed as episodes end.

    python examples/python/random_rollout.py --num-envs 1024 --steps 500
"""

from __future__ import annotations

import argparse
import time

import gymnasium as gym
import numpy as np

import quadbatch  # noqa: F401  (registers the quadbatch/* environments)


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--env", default="quadbatch/Hover-v0")
    parser.add_argument("--num-envs", type=int, default=1024)
    parser.add_argument("--steps", type=int, default=500)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()

    envs = gym.make_vec(args.env, num_envs=args.num_envs)
    obs, _ = envs.reset(seed=args.seed)
    rng = np.random.default_rng(args.seed)
    returns: list[float] = []
    start = time.perf_counter()
    for _ in range(args.steps):
        actions = rng.uniform(-1.0, 1.0, size=envs.action_space.shape).astype(np.float32)
        obs, rewards, terminations, truncations, infos = envs.step(actions)
        if "episode" in infos:
            returns.extend(infos["episode"]["r"][infos["_episode"]].tolist())
    wall = time.perf_counter() - start
    print(f"{args.steps * args.num_envs / wall:.3g} env steps/s over {args.num_envs} envs")
    if returns:
        print(f"{len(returns)} episodes ended, mean return {np.mean(returns):.3f}")
    envs.close()


if __name__ == "__main__":
    main()
