"""PPO (Stable-Baselines3) learning to hover on quadbatch's vectorized environment.

    pip install "./python[sb3]"        # stable-baselines3 and torch
    python examples/python/ppo_hover.py --csv ppo_hover.csv --plot ppo_hover.png

Trains SB3's PPO (15 M steps by default, about 6 minutes on 2 cores) over
`quadbatch.sb3.VecEnv` (hover task, collective thrust + body-rate actions, 500 Hz
physics and a 50 Hz policy, observations and rewards normalized by SB3's `VecNormalize`).
After every rollout it prints and records the reward curve: the mean return and length
of the episodes that ended during the rollout, and the share of them that ran to the
time limit instead of crashing. `--csv` writes that curve, `--plot` a PNG of it (needs
matplotlib), `--save` the policy and the normalization statistics.

At the end it flies the deterministic policy on fresh episodes (another seed) and, on the
same episodes, the PD hover policy of `pd_hover.py`, and reports for each the mean
return, the share of episodes that reached the time limit, and the position error at the
end of the episode.
"""

from __future__ import annotations

import argparse
import csv
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

import numpy as np
import torch
from pd_hover import PdHover
from stable_baselines3 import PPO
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.vec_env import VecNormalize

from quadbatch.sb3 import VecEnv

#: Columns of the reward-curve CSV.
CURVE_COLUMNS = [
    "timesteps",
    "wall_s",
    "episodes",
    "mean_return",
    "mean_length",
    "time_limit_share",
]


class Curve(BaseCallback):
    """Records, after every rollout, the episodes that ended during it."""

    def __init__(self) -> None:
        super().__init__()
        self.start = time.perf_counter()
        self.rows: list[dict[str, float]] = []
        self._returns: list[float] = []
        self._lengths: list[int] = []
        self._time_limit = 0

    def _on_step(self) -> bool:
        for info in self.locals["infos"]:
            episode = info.get("episode")
            if episode is not None:
                self._returns.append(episode["r"])
                self._lengths.append(episode["l"])
                self._time_limit += bool(info["TimeLimit.truncated"])
        return True

    def _on_rollout_end(self) -> None:
        if not self._returns:
            return
        row = {
            "timesteps": self.num_timesteps,
            "wall_s": round(time.perf_counter() - self.start, 2),
            "episodes": len(self._returns),
            "mean_return": round(float(np.mean(self._returns)), 3),
            "mean_length": round(float(np.mean(self._lengths)), 1),
            "time_limit_share": round(self._time_limit / len(self._returns), 4),
        }
        self.rows.append(row)
        print(
            f"{row['timesteps']:>9d} steps {row['wall_s']:7.1f} s  "
            f"return {row['mean_return']:8.2f}  length {row['mean_length']:6.1f}  "
            f"to the time limit {row['time_limit_share']:6.1%}  ({row['episodes']} episodes)",
            flush=True,
        )
        self._returns, self._lengths, self._time_limit = [], [], 0


@dataclass
class Evaluation:
    """One policy flown for one episode in each of `num_envs` environments."""

    mean_return: float
    time_limit_share: float
    final_error_median: float
    final_error_p90: float
    final_error_max: float

    def line(self, name: str) -> str:
        return (
            f"{name:>4}: mean return {self.mean_return:7.2f}, "
            f"{self.time_limit_share:6.1%} to the time limit; final position error "
            f"median {self.final_error_median * 1000:.3g} mm, "
            f"p90 {self.final_error_p90 * 1000:.3g} mm, max {self.final_error_max * 1000:.3g} mm"
        )


def evaluate(policy: Callable[[np.ndarray], np.ndarray], env: VecEnv, seed: int) -> Evaluation:
    """Flies the first episode of every environment; the final error is the distance to
    the target in the episode's last observation (of those that reached the time limit)."""
    n = env.num_envs
    err = [env.env.observation_names.index(c) for c in ("ex", "ey", "ez")]
    env.seed(seed)
    obs = env.reset()
    returns = np.zeros(n)
    running = np.ones(n, dtype=bool)
    finals: list[float] = []
    timed_out = 0
    while running.any():
        obs, rewards, dones, infos = env.step(policy(obs))
        returns[running] += rewards[running]
        for i in np.flatnonzero(dones & running):
            if infos[i]["TimeLimit.truncated"]:
                timed_out += 1
                finals.append(float(np.linalg.norm(infos[i]["terminal_observation"][err])))
        running &= ~dones
    dist = np.asarray(finals) if finals else np.array([np.nan])
    return Evaluation(
        float(returns.mean()),
        timed_out / n,
        float(np.median(dist)),
        float(np.quantile(dist, 0.9)),
        float(dist.max()),
    )


def write_csv(path: Path, rows: list[dict[str, float]]) -> None:
    with path.open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=CURVE_COLUMNS)
        writer.writeheader()
        writer.writerows(rows)


def plot(path: Path, rows: list[dict[str, float]]) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    steps = [r["timesteps"] / 1e6 for r in rows]
    fig, ax = plt.subplots(figsize=(6, 3.5))
    ax.plot(steps, [r["mean_return"] for r in rows], label="mean episode return")
    ax.set_xlabel("environment steps (millions)")
    ax.set_ylabel("return")
    share = ax.twinx()
    share.plot(steps, [r["time_limit_share"] for r in rows], color="tab:orange", alpha=0.6)
    share.set_ylabel("episodes to the time limit", color="tab:orange")
    share.set_ylim(0, 1.05)
    ax.set_title("PPO hover (quadbatch, CTBR actions)")
    fig.tight_layout()
    fig.savefig(path, dpi=120)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--num-envs", type=int, default=256)
    parser.add_argument("--timesteps", type=int, default=15_000_000)
    parser.add_argument("--n-steps", type=int, default=64, help="steps per env per rollout")
    parser.add_argument("--batch-size", type=int, default=4096)
    parser.add_argument("--epochs", type=int, default=5)
    parser.add_argument("--lr", type=float, default=3e-4)
    parser.add_argument("--net", type=int, nargs="+", default=[64, 64])
    parser.add_argument("--log-std-init", type=float, default=-1.0)
    parser.add_argument("--episode-steps", type=int, default=500, help="time limit (50 Hz)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--threads", type=int, default=1, help="torch threads")
    parser.add_argument("--eval-envs", type=int, default=256)
    parser.add_argument("--csv", type=Path, help="write the reward curve here")
    parser.add_argument("--plot", type=Path, help="write a PNG of the curve here")
    parser.add_argument("--save", type=Path, help="save the policy (.zip) and VecNormalize")
    args = parser.parse_args()
    torch.set_num_threads(args.threads)

    env_config: dict[str, Any] = {
        "task": "hover",
        "action": "ctbr",
        "max_episode_steps": args.episode_steps,
    }
    venv = VecNormalize(
        VecEnv(args.num_envs, seed=args.seed, **env_config),
        norm_obs=True,
        norm_reward=True,
        gamma=0.99,
    )
    model = PPO(
        "MlpPolicy",
        venv,
        n_steps=args.n_steps,
        batch_size=args.batch_size,
        n_epochs=args.epochs,
        learning_rate=args.lr,
        gamma=0.99,
        gae_lambda=0.95,
        clip_range=0.2,
        ent_coef=0.0,
        max_grad_norm=0.5,
        policy_kwargs={"net_arch": args.net, "log_std_init": args.log_std_init},
        seed=args.seed,
        device="cpu",
        verbose=0,
    )
    curve = Curve()
    model.learn(total_timesteps=args.timesteps, callback=curve)
    wall = time.perf_counter() - curve.start
    print(f"trained {model.num_timesteps} steps in {wall:.1f} s")
    if args.csv:
        write_csv(args.csv, curve.rows)
    if args.plot:
        plot(args.plot, curve.rows)
    if args.save:
        model.save(args.save.with_suffix(".zip"))
        venv.save(str(args.save.with_suffix(".vecnormalize.pkl")))

    # Evaluation: the same fresh episodes (seed + 1000) for the PPO policy and the PD law.
    venv.training = False
    eval_env = VecEnv(args.eval_envs, **env_config)

    def ppo_policy(obs: np.ndarray) -> np.ndarray:
        actions, _ = model.predict(venv.normalize_obs(obs), deterministic=True)
        return actions

    pd = PdHover(eval_env.env.observation_names, eval_env.env.config["limits"]["rates"])
    print(evaluate(ppo_policy, eval_env, args.seed + 1000).line("PPO"))
    print(evaluate(pd, eval_env, args.seed + 1000).line("PD"))


if __name__ == "__main__":
    main()
