"""quadbatch: batched quadrotor simulation in Rust (CPU via rayon, GPU via WGSL), from Python.

- `quadbatch.Sim`: a batch of quadrotors, numpy in and out.
- `quadbatch.VecEnv`: a `gymnasium.vector.VectorEnv` over the Rust quadrotor environment,
  also registered as `quadbatch/Hover-v0`, `quadbatch/Waypoint-v0` and
  `quadbatch/Track-v0` for `gymnasium.make_vec`.
- `quadbatch.PlanarVecEnv`: the same over the planar 2-D drone, registered as
  `quadbatch/PlanarHover-v0`, `quadbatch/PlanarWaypoint-v0` and `quadbatch/PlanarTrack-v0`.
- `quadbatch.sweep`: a Monte-Carlo gain sweep (or one shard of it), returning its summary.
- `quadbatch.sb3.VecEnv`, `quadbatch.sb3.PlanarVecEnv`: the environments as
  Stable-Baselines3 `VecEnv`s (import them explicitly; needs stable-baselines3).
"""

from __future__ import annotations

import gymnasium as _gym

from quadbatch._quadbatch import (
    METRIC_COLUMNS,
    STATE_COLUMNS,
    STATUS_NAMES,
    Sim,
    __version__,
    sweep,
)
from quadbatch.env import DroneVecEnv, PlanarVecEnv, VecEnv, has_rust_env

__all__ = [
    "METRIC_COLUMNS",
    "STATE_COLUMNS",
    "STATUS_NAMES",
    "DroneVecEnv",
    "PlanarVecEnv",
    "Sim",
    "VecEnv",
    "__version__",
    "has_rust_env",
    "sweep",
]

#: The environments `gymnasium.make_vec` knows, and their entry points.
ENV_IDS = {
    "quadbatch/Hover-v0": "quadbatch.env:make_hover",
    "quadbatch/Waypoint-v0": "quadbatch.env:make_waypoint",
    "quadbatch/Track-v0": "quadbatch.env:make_track",
    "quadbatch/PlanarHover-v0": "quadbatch.env:make_planar_hover",
    "quadbatch/PlanarWaypoint-v0": "quadbatch.env:make_planar_waypoint",
    "quadbatch/PlanarTrack-v0": "quadbatch.env:make_planar_track",
}


def _register() -> None:
    for env_id, entry_point in ENV_IDS.items():
        if env_id not in _gym.registry:
            _gym.register(id=env_id, vector_entry_point=entry_point)


_register()
