"""Side-by-side throughput of quadbatch and peer drone simulators on the same machine.

The orchestrator (``main``) runs every measurement in its own worker subprocess (so JAX's
XLA flags can differ between runs, a slow size can be cut off by a timeout, and memory is
returned between sizes), then prints one table and writes the raw records as JSON.

Workers:

* ``crazyflow-sim``: ``crazyflow.sim.Sim`` with first-principles dynamics and its own
  Mellinger cascade (state -> attitude -> force/torque -> rotor speeds), every world
  holding a position 1 m away from its start, as ``quadbatch bench`` does.
* ``crazyflow-env``: the gymnasium vector env ``DroneReachPos-v0`` (``ReachPosEnv``) with
  its defaults, stepped with a constant hover action.
* ``rotorpy-sim``: RotorPy's ``Multirotor`` with its ``SE3Control``, one drone in a Python
  loop (optional; ``--rotorpy``).

quadbatch itself is timed by calling ``quadbatch bench --json``.
"""

from __future__ import annotations

import argparse
import datetime as dt
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

# Integrator names: quadbatch -> Crazyflow. RotorPy uses scipy's solve_ivp (RK45) only.
CRAZYFLOW_INTEGRATOR = {"euler": "euler", "semi-implicit-euler": "symplectic_euler", "rk4": "rk4"}

TARGET = (1.0, 0.0, 1.0)  # every drone starts at the origin and holds this position (m)

Record = dict[str, Any]


# --------------------------------------------------------------------------------------
# Workers (run inside the peer's venv, one configuration per process)
# --------------------------------------------------------------------------------------


def _timed_calls(
    call: Callable[[], None], sync: Callable[[], None], min_time: float
) -> tuple[int, float]:
    """Repeat ``call`` until ``min_time`` seconds have passed; return (calls, wall s)."""
    calls = 0
    start = time.perf_counter()
    while True:
        call()
        sync()
        calls += 1
        wall = time.perf_counter() - start
        if wall >= min_time:
            return calls, wall


def worker_crazyflow_sim(args: argparse.Namespace) -> Record:
    import jax
    import jax.numpy as jnp
    import numpy as np
    from crazyflow.control import Control
    from crazyflow.sim import Sim
    from crazyflow.sim.integration import Integrator

    n, steps, devices = args.drones, args.steps, args.devices
    mesh = None
    if devices > 1:
        from crazyflow.sim.sharding import world_mesh

        mesh = world_mesh(jax.devices("cpu")[:devices])
    t0 = time.perf_counter()
    sim = Sim(
        n_worlds=n,
        n_drones=1,
        control=Control.state,
        integrator=Integrator(CRAZYFLOW_INTEGRATOR[args.integrator]),
        freq=args.freq,
        state_freq=args.state_freq,
        attitude_freq=args.freq,
        force_torque_freq=args.freq,
        device="cpu",
        mesh=mesh,
    )
    build_s = time.perf_counter() - t0
    cmd = np.zeros((n, 1, 16), dtype=np.float32)
    cmd[..., 0:3] = TARGET
    cmd[..., 12] = 1.0  # quaternion [x, y, z, w]: yaw 0
    sim.state_control(jnp.asarray(cmd))

    def call() -> None:
        sim.step(steps)

    def sync() -> None:
        sim.data.states.pos.block_until_ready()

    # The first call traces and compiles; the second compiles again (the step flips a
    # static field of the sim data); from the third call on the step is cached.
    warm: list[float] = []
    for _ in range(3):
        t0 = time.perf_counter()
        call()
        sync()
        warm.append(time.perf_counter() - t0)
    calls, wall = _timed_calls(call, sync, args.min_time)
    first_call_s = warm[0]
    compile_s = max(warm[0] + warm[1] - 2 * wall / calls, 0.0)
    pos = np.asarray(sim.data.states.pos)[:, 0, :]
    err = float(np.max(np.linalg.norm(pos - np.asarray(TARGET), axis=-1)))
    return {
        "peer": "crazyflow",
        "kind": "sim",
        "drones": n,
        "integrator": args.integrator,
        "peer_integrator": CRAZYFLOW_INTEGRATOR[args.integrator],
        "dynamics": str(sim.dynamics),
        "drone": str(sim.drone),
        "freq_hz": args.freq,
        "state_ctrl_hz": args.state_freq,
        "devices": devices,
        "steps_per_call": steps,
        "steps": calls * steps,
        "wall_s": wall,
        "drone_steps_per_s": n * calls * steps / wall,
        "build_s": build_s,
        "compile_s": compile_s,
        "warmup_calls_s": warm,
        "first_call_s": first_call_s,
        "max_pos_err_m": err,
        "jax": jax.__version__,
        "jax_devices": len(jax.devices("cpu")),
    }


def worker_crazyflow_env(args: argparse.Namespace) -> Record:
    import crazyflow.envs  # noqa: F401  (registers the envs)
    import gymnasium
    import jax
    import jax.numpy as jnp
    import numpy as np
    from crazyflow.dynamics import load_params

    n = args.drones
    t0 = time.perf_counter()
    env = gymnasium.make_vec("DroneReachPos-v0", num_envs=n, device="cpu")
    base = env.unwrapped
    build_s = time.perf_counter() - t0
    params = load_params(base.sim.dynamics, base.sim.drone)
    hover = np.zeros((n, 4), dtype=np.float32)
    hover[:, 3] = float(params["mass"]) * 9.81  # [roll, pitch, yaw, collective thrust (N)]
    action = jnp.asarray(hover)
    env.reset(seed=0)
    obs: dict[str, Any] = {}

    def call() -> None:
        nonlocal obs
        obs, _, _, _, _ = env.step(action)

    def sync() -> None:
        obs["pos"].block_until_ready()

    t0 = time.perf_counter()
    call()
    sync()
    first_call_s = time.perf_counter() - t0
    for _ in range(20):  # the autoreset path and every jitted helper compiled
        call()
    sync()
    calls, wall = _timed_calls(call, sync, args.min_time)
    substeps = int(base.n_substeps)
    env.close()
    return {
        "peer": "crazyflow",
        "kind": "env",
        "env": "DroneReachPos-v0",
        "drones": n,
        "peer_integrator": str(base.sim.integrator),
        "dynamics": str(base.sim.dynamics),
        "drone": str(base.sim.drone),
        "control": str(base.sim.control),
        "freq_hz": int(base.sim.freq),
        "env_hz": int(base.freq),
        "substeps": substeps,
        "calls": calls,
        "wall_s": wall,
        "env_calls_per_s": calls / wall,
        "env_steps_per_s": n * calls / wall,
        "drone_steps_per_s": n * calls * substeps / wall,
        "build_s": build_s,
        "first_call_s": first_call_s,
        "jax": jax.__version__,
    }


def worker_rotorpy_sim(args: argparse.Namespace) -> Record:
    import numpy as np
    from rotorpy.controllers.quadrotor_control import SE3Control
    from rotorpy.vehicles.crazyflie_params import quad_params
    from rotorpy.vehicles.multirotor import Multirotor

    dt_s = 1.0 / args.freq
    vehicle = Multirotor(quad_params)
    controller = SE3Control(quad_params)
    state = dict(vehicle.initial_state)
    flat = {
        "x": np.array(TARGET),
        "x_dot": np.zeros(3),
        "x_ddot": np.zeros(3),
        "x_dddot": np.zeros(3),
        "x_ddddot": np.zeros(3),
        "yaw": 0.0,
        "yaw_dot": 0.0,
        "yaw_ddot": 0.0,
    }
    steps_done = 0

    def call() -> None:
        nonlocal state, steps_done
        for _ in range(args.steps):
            control = controller.update(steps_done * dt_s, state, flat)
            state = vehicle.step(state, control, dt_s)
            steps_done += 1

    calls, wall = _timed_calls(call, lambda: None, args.min_time)
    err = float(np.linalg.norm(np.asarray(state["x"]) - np.asarray(TARGET)))
    return {
        "peer": "rotorpy",
        "kind": "sim",
        "drones": 1,
        "integrator": args.integrator,
        "peer_integrator": "scipy solve_ivp RK45",
        "freq_hz": args.freq,
        "steps_per_call": args.steps,
        "steps": calls * args.steps,
        "wall_s": wall,
        "drone_steps_per_s": calls * args.steps / wall,
        "max_pos_err_m": err,
    }


WORKERS = {
    "crazyflow-sim": worker_crazyflow_sim,
    "crazyflow-env": worker_crazyflow_env,
    "rotorpy-sim": worker_rotorpy_sim,
}


# --------------------------------------------------------------------------------------
# Orchestrator
# --------------------------------------------------------------------------------------


@dataclass
class Outcome:
    record: Record | None
    note: str = ""


def run_worker(
    python: str, worker: str, options: list[str], timeout: float, env: dict[str, str]
) -> Outcome:
    cmd = [python, str(Path(__file__).resolve()), "worker", worker, *options]
    try:
        # MuJoCo writes MUJOCO_LOG.TXT into the working directory: keep it out of the repo.
        with tempfile.TemporaryDirectory(prefix="quadbatch-peers-") as cwd:
            proc = subprocess.run(
                cmd, capture_output=True, text=True, timeout=timeout, env=env, cwd=cwd
            )
    except subprocess.TimeoutExpired:
        return Outcome(None, f"skipped: over {timeout:.0f} s")
    if proc.returncode != 0:
        tail = (proc.stderr or proc.stdout).strip().splitlines()[-3:]
        return Outcome(None, "failed: " + " | ".join(tail))
    lines = [ln for ln in proc.stdout.splitlines() if ln.startswith("{")]
    return Outcome(json.loads(lines[-1]))


def run_quadbatch(
    binary: str, n: int, integrator: str, steps: int, min_time: float, timeout: float
) -> Outcome:
    cmd = [
        binary,
        "bench",
        "--backend",
        "cpu",
        "--drones",
        str(n),
        "--integrator",
        integrator,
        "--controller",
        "cascaded",
        "--steps-per-call",
        str(steps),
        "--min-time",
        str(min_time),
        "--json",
    ]
    try:
        proc = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout)
    except subprocess.TimeoutExpired:
        return Outcome(None, f"skipped: over {timeout:.0f} s")
    if proc.returncode != 0:
        return Outcome(None, "failed: " + proc.stderr.strip().splitlines()[-1])
    lines = [ln for ln in proc.stdout.splitlines() if ln.startswith("{")]
    return Outcome(json.loads(lines[-1]))


def cpu_model() -> str:
    try:
        out = subprocess.run(["lscpu"], capture_output=True, text=True, check=True).stdout
    except (OSError, subprocess.CalledProcessError):
        return platform.processor() or "unknown"
    for line in out.splitlines():
        if line.startswith("Model name:"):
            return line.split(":", 1)[1].strip()
    return "unknown"


def pip_version(python: str, package: str) -> str:
    code = f"import importlib.metadata as m; print(m.version({package!r}))"
    proc = subprocess.run([python, "-c", code], capture_output=True, text=True)
    return proc.stdout.strip() if proc.returncode == 0 else "not installed"


def load_avg() -> str:
    """The 1, 5 and 15 minute load averages, e.g. "0.12 0.30 0.25"."""
    if not hasattr(os, "getloadavg"):
        return "n/a"
    return " ".join(f"{x:.2f}" for x in os.getloadavg())


def sci(x: float | None) -> str:
    return "—" if x is None else f"{x:.3g}"


def ratio(q: float | None, c: float | None) -> str:
    if not q or not c:
        return "—"
    return f"{q / c:.0f}" if q / c >= 100 else f"{q / c:.2g}"


def render(header: list[str], rows: list[list[str]]) -> str:
    widths = [
        max(len(h), *(len(r[i]) for r in rows)) if rows else len(h) for i, h in enumerate(header)
    ]

    def line(cells: list[str]) -> str:
        return "| " + " | ".join(c.rjust(w) for c, w in zip(cells, widths, strict=True)) + " |"

    sep = "|" + "|".join("-" * (w + 2) for w in widths) + "|"
    return "\n".join([line(header), sep, *(line(r) for r in rows)])


def worker_env(devices: int) -> dict[str, str]:
    env = dict(os.environ)
    env["JAX_PLATFORMS"] = "cpu"
    flags = env.get("XLA_FLAGS", "")
    if devices > 1:
        flags = f"{flags} --xla_force_host_platform_device_count={devices}".strip()
    env["XLA_FLAGS"] = flags
    return env


def main(argv: list[str]) -> int:
    p = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    p.add_argument("--quadbatch", required=True, help="path of the quadbatch binary")
    p.add_argument("--python", default=sys.executable, help="the peer venv's python")
    p.add_argument("--drones", default="1,1024,4096,65536", help="comma-separated N")
    p.add_argument(
        "--integrators",
        default="rk4,euler",
        help="comma-separated: euler, semi-implicit-euler, rk4",
    )
    p.add_argument("--steps", type=int, default=500, help="physics steps per call (both sides)")
    p.add_argument(
        "--freq", type=int, default=500, help="physics rate (Hz); quadbatch runs at 500 Hz"
    )
    p.add_argument("--state-freq", type=int, default=500, help="Crazyflow position-loop rate (Hz)")
    p.add_argument(
        "--min-time", type=float, default=2.0, help="repeat calls for at least this long (s)"
    )
    p.add_argument(
        "--timeout", type=float, default=600.0, help="per-measurement limit (s); over it, skipped"
    )
    p.add_argument(
        "--devices",
        default="1,auto",
        help="Crazyflow JAX CPU devices, comma-separated ('auto' = cores)",
    )
    p.add_argument("--env-drones", default="1,4096", help="N for the gymnasium env (empty: skip)")
    p.add_argument("--rotorpy", action="store_true", help="also time RotorPy (N = 1)")
    p.add_argument("--json-out", default="", help="write all records to this JSON file")
    a = p.parse_args(argv)

    if a.freq != 500:
        print(
            "note: quadbatch bench runs at dt = 2 ms (500 Hz); --freq only changes the peer",
            file=sys.stderr,
        )
    sizes = [int(s) for s in a.drones.split(",") if s]
    integrators = [s for s in a.integrators.split(",") if s]
    cores = os.cpu_count() or 1
    device_counts = sorted({cores if d == "auto" else int(d) for d in a.devices.split(",") if d})
    env_sizes = [int(s) for s in a.env_drones.split(",") if s]
    meta = {
        "date_utc": dt.datetime.now(dt.UTC).strftime("%Y-%m-%d %H:%M UTC"),
        "cpu": cpu_model(),
        "cores": cores,
        "load_avg": load_avg(),
        "python": platform.python_version(),
        "crazyflow": pip_version(a.python, "crazyflow"),
        "jax": pip_version(a.python, "jax"),
        "rotorpy": pip_version(a.python, "rotorpy") if a.rotorpy else "not run",
        "steps_per_call": a.steps,
        "freq_hz": a.freq,
    }
    common = ["--steps", str(a.steps), "--freq", str(a.freq), "--min-time", str(a.min_time)]
    records: list[Record] = []
    rows: list[list[str]] = []
    notes: list[str] = []

    def log(msg: str) -> None:
        print(msg, file=sys.stderr, flush=True)

    rotorpy: Outcome | None = None
    for integ in integrators:
        for n in sizes:
            log(f"quadbatch   {integ:>5} N={n} ...")
            qb = run_quadbatch(a.quadbatch, n, integ, a.steps, a.min_time, a.timeout)
            if qb.record:
                qb.record["peer"] = "quadbatch"
                records.append(qb.record)
            else:
                notes.append(f"quadbatch {integ} N={n}: {qb.note}")
            for d in device_counts:
                if d > 1 and (n % d != 0 or n < d):
                    continue
                log(f"crazyflow   {integ:>5} N={n} devices={d} ...")
                opts = [*common, "--drones", str(n), "--integrator", integ, "--devices", str(d)]
                opts += ["--state-freq", str(a.state_freq)]
                cf = run_worker(a.python, "crazyflow-sim", opts, a.timeout, worker_env(d))
                if cf.record:
                    records.append(cf.record)
                else:
                    notes.append(f"crazyflow {integ} N={n} devices={d}: {cf.note}")
                q = qb.record["drone_steps_per_s"] if qb.record else None
                c = cf.record["drone_steps_per_s"] if cf.record else None
                rows.append(
                    [
                        str(n),
                        integ,
                        f"crazyflow ({d} dev)",
                        sci(q),
                        sci(c),
                        ratio(q, c),
                        f"{cf.record['compile_s']:.1f}" if cf.record else cf.note[:24],
                    ]
                )
        if a.rotorpy:
            if rotorpy is None:  # one measurement (RotorPy has one integrator), one row each
                log("rotorpy     N=1 ...")
                rotorpy = run_worker(
                    a.python,
                    "rotorpy-sim",
                    [*common, "--drones", "1", "--integrator", integ],
                    a.timeout,
                    worker_env(1),
                )
                if rotorpy.record:
                    records.append(rotorpy.record)
                else:
                    notes.append(f"rotorpy: {rotorpy.note}")
            q = next(
                (
                    r["drone_steps_per_s"]
                    for r in records
                    if r.get("peer") == "quadbatch"
                    and r["drones"] == 1
                    and r["integrator"] == integ
                ),
                None,
            )
            c = rotorpy.record["drone_steps_per_s"] if rotorpy.record else None
            rows.append(["1", integ, "rotorpy (RK45)", sci(q), sci(c), ratio(q, c), "—"])

    env_rows: list[list[str]] = []
    for n in env_sizes:
        log(f"crazyflow env N={n} ...")
        ev = run_worker(
            a.python,
            "crazyflow-env",
            ["--drones", str(n), "--min-time", str(a.min_time)],
            a.timeout,
            worker_env(1),
        )
        if ev.record:
            records.append(ev.record)
            r = ev.record
            env_rows.append(
                [
                    str(n),
                    r["dynamics"],
                    r["control"],
                    str(r["substeps"]),
                    sci(r["env_calls_per_s"]),
                    sci(r["env_steps_per_s"]),
                    sci(r["drone_steps_per_s"]),
                ]
            )
        else:
            notes.append(f"crazyflow env N={n}: {ev.note}")

    print(
        f"# quadbatch vs peers — {meta['date_utc']}\n"
        f"CPU: {meta['cpu']}, {cores} cores (load average at start {meta['load_avg']})\n"
        f"crazyflow {meta['crazyflow']} (jax {meta['jax']}), rotorpy {meta['rotorpy']}; "
        f"{a.freq} Hz physics, {a.steps} steps per call, calls repeated for >= {a.min_time} s\n"
    )
    print(
        render(
            [
                "N",
                "integrator",
                "peer",
                "quadbatch drone-steps/s",
                "peer drone-steps/s",
                "quadbatch/peer",
                "peer jit s",
            ],
            rows,
        )
    )
    if env_rows:
        print("\nCrazyflow gymnasium env (DroneReachPos-v0, defaults, constant hover action):\n")
        print(
            render(
                [
                    "N",
                    "dynamics",
                    "action",
                    "substeps",
                    "env calls/s",
                    "env steps/s",
                    "physics drone-steps/s",
                ],
                env_rows,
            )
        )
    threads = sorted({r["threads"] for r in records if r.get("peer") == "quadbatch"})
    meta["quadbatch_threads"] = threads
    meta["load_avg_end"] = load_avg()
    print(
        f"\nquadbatch: CPU backend, {'/'.join(map(str, threads)) or '?'} rayon threads; "
        f"load average at end {meta['load_avg_end']}"
    )
    for note in notes:
        print(f"note: {note}")
    if a.json_out:
        Path(a.json_out).write_text(json.dumps({"meta": meta, "records": records}, indent=1) + "\n")
    return 0


def worker_main(argv: list[str]) -> int:
    p = argparse.ArgumentParser()
    p.add_argument("worker", choices=sorted(WORKERS))
    p.add_argument("--drones", type=int, required=True)
    p.add_argument("--integrator", default="rk4", choices=sorted(CRAZYFLOW_INTEGRATOR))
    p.add_argument("--steps", type=int, default=500)
    p.add_argument("--freq", type=int, default=500)
    p.add_argument("--state-freq", type=int, default=500)
    p.add_argument("--min-time", type=float, default=2.0)
    p.add_argument("--devices", type=int, default=1)
    a = p.parse_args(argv)
    print(json.dumps(WORKERS[a.worker](a)), flush=True)
    return 0


if __name__ == "__main__":
    if len(sys.argv) > 1 and sys.argv[1] == "worker":
        sys.exit(worker_main(sys.argv[2:]))
    sys.exit(main(sys.argv[1:]))
