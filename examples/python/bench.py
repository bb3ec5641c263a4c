"""Env steps per second from Python, next to the Rust loop in the same process.

    python examples/python/bench.py [--sizes 1,1024,4096,65536] [--seconds 2]

For each `num_envs`, with the default environment config (hover, CTBR actions,
decimation 10, RK4, CPU backend): the Rust loop (`RustVecEnv.benchmark`: env steps in
Rust with a fresh result each step, no Python in between), the raw binding
(`RustVecEnv.step` from a Python loop) and the gymnasium wrapper (`quadbatch.VecEnv.step`
from a Python loop, infos included). Prints one row per size and the wrapper's share of
the Rust loop's throughput.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time

import numpy as np

import quadbatch


def loop_rate(step, actions: np.ndarray, n: int, seconds: float) -> float:
    """Env steps per second of calling `step(actions)` for about `seconds`."""
    step(actions)
    calls, start = 0, time.perf_counter()
    while True:
        for _ in range(10):
            step(actions)
        calls += 10
        elapsed = time.perf_counter() - start
        if elapsed >= seconds:
            return calls * n / elapsed


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--sizes", default="1,1024,4096,65536")
    parser.add_argument("--seconds", type=float, default=3.0, help="per loop and size")
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()

    rows = []
    for n in [int(s) for s in args.sizes.split(",")]:
        env = quadbatch.VecEnv(n, max_episode_steps=1_000_000)
        env.reset(seed=0)
        actions = np.zeros((n, env.action_dim), dtype=np.float32)
        rust = env.rust_env
        # The Rust loop: as many steps as take about `seconds / rounds`. The three loops
        # take turns `rounds` times and the best rate of each counts, so that a burst of
        # other load on the machine does not land on one of them only.
        share = args.seconds / args.rounds
        steps = max(10, int(share * loop_rate(rust.step, actions, n, 0.2) / n))
        rust_rate = raw_rate = gym_rate = 0.0
        for _ in range(args.rounds):
            rust_rate = max(rust_rate, steps * n / rust.benchmark(actions, steps))
            raw_rate = max(raw_rate, loop_rate(rust.step, actions, n, share))
            gym_rate = max(gym_rate, loop_rate(env.step, actions, n, share))
        rows.append(
            {
                "num_envs": n,
                "rust_loop": rust_rate,
                "binding": raw_rate,
                "gymnasium": gym_rate,
                "gymnasium_share": gym_rate / rust_rate,
            }
        )
    if args.json:
        print(
            json.dumps(
                {"cpu": platform.processor(), "cores": os.cpu_count(), "rows": rows}, indent=2
            )
        )
        return
    print(f"env steps/s, {os.cpu_count()} cores ({platform.machine()})")
    print(f"{'num_envs':>9} {'rust loop':>12} {'binding':>12} {'gymnasium':>12} {'share':>7}")
    for r in rows:
        print(
            f"{r['num_envs']:>9} {r['rust_loop']:>12.4g} {r['binding']:>12.4g} "
            f"{r['gymnasium']:>12.4g} {100 * r['gymnasium_share']:>6.1f}%"
        )


if __name__ == "__main__":
    main()
