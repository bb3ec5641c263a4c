"""`quadbatch.sb3.VecEnv` and `quadbatch.sb3.PlanarVecEnv`: the Rust environments (the
quadrotor's and the planar drone's) behind Stable-Baselines3's `VecEnv`.

Importing this module needs `stable-baselines3` (`pip install "./python[sb3]"`); the rest
of the package does not. SB3 resets finished environments in the same step, so the
adapter runs the Rust environment in same-step autoreset mode: a finished environment's
last observation is `infos[i]["terminal_observation"]`, `infos[i]["TimeLimit.truncated"]`
is True exactly when the time limit cut the episode (and False when it terminated), and
`infos[i]["episode"]` holds its statistics as SB3's `Monitor` writes them (`r` the sum of
its rewards, `l` its length, `t` seconds since the adapter was made).

All `num_envs` environments live in one Rust batch, so attributes and methods belong to
the batch: `get_attr` returns the batch's value once per index asked for,
`env_method` calls the batch's method once and returns its result once per index, and
`set_attr` sets a value for every environment at once (a subset of the indices is an
error).
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from typing import Any, ClassVar

import numpy as np

try:
    from stable_baselines3.common.monitor import Monitor as _Sb3Monitor
    from stable_baselines3.common.vec_env.base_vec_env import VecEnv as _Sb3VecEnv
except ImportError as e:  # pragma: no cover - exercised only without SB3
    raise ImportError("quadbatch.sb3 needs stable-baselines3: pip install stable-baselines3") from e

import gymnasium as gym

from quadbatch.env import DroneVecEnv as _GymDroneVecEnv
from quadbatch.env import PlanarVecEnv as _GymPlanarVecEnv
from quadbatch.env import VecEnv as _GymVecEnv

__all__ = ["DroneVecEnv", "PlanarVecEnv", "VecEnv"]


class DroneVecEnv(_Sb3VecEnv):
    """`num_envs` quadbatch environments of one vehicle as one SB3 `VecEnv`: what
    `VecEnv` (quadrotors) and `PlanarVecEnv` (planar drones) share.

    The keywords are those of the gymnasium class `gym_class` (the fields of the
    vehicle's Rust config); `autoreset` may only be `"same-step"`, the mode SB3 needs
    (the default here).
    """

    #: The gymnasium vector environment class this adapts.
    gym_class: ClassVar[type[_GymDroneVecEnv]] = _GymDroneVecEnv

    def __init__(self, num_envs: int = 1, **config: Any) -> None:
        mode = config.pop("autoreset", "same-step")
        if mode not in ("same-step", gym.vector.AutoresetMode.SAME_STEP):
            raise ValueError(
                f"invalid value for `autoreset`: got {mode!r}; Stable-Baselines3 needs 'same-step'"
            )
        #: The gymnasium vector environment this adapts (same-step autoreset).
        self.env = self.gym_class(num_envs, autoreset="same-step", **config)
        super().__init__(
            self.env.num_envs, self.env.single_observation_space, self.env.single_action_space
        )
        self._actions: np.ndarray | None = None
        self._t_start = time.perf_counter()

    def reset(self) -> np.ndarray:
        """Resets every environment.

        After `seed(s)` the next reset restarts the random streams with `s` (environment
        `i` draws from stream `s + i`, the seeds SB3 hands out); options set with
        `set_options` (only `reset_mask`) are passed on once.
        """
        # `_seeds`, `_options` and their resets come from SB3's base class (older
        # releases have no options).
        seed = (getattr(self, "_seeds", None) or [None])[0]
        options = (getattr(self, "_options", None) or [{}])[0]
        obs, _ = self.env.reset(seed=seed, options=options or None)
        for clear in ("_reset_seeds", "_reset_options"):
            if hasattr(self, clear):
                getattr(self, clear)()
        self.reset_infos = [{} for _ in range(self.num_envs)]
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        """Takes the actions of the next step: `(num_envs, action_dim)`, any float dtype."""
        actions = np.ascontiguousarray(actions, dtype=np.float32)
        expected = (self.num_envs, self.env.action_dim)
        if actions.shape != expected:
            raise ValueError(f"`actions` must have shape {expected}; got shape {actions.shape}")
        self._actions = actions

    def step(
        self, actions: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[dict[str, Any]]]:
        """`step_async(actions)` then `step_wait()`: `(obs, rewards, dones, infos)`."""
        self.step_async(actions)
        return self.step_wait()

    def step_wait(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[dict[str, Any]]]:
        """Steps every environment with the actions given to `step_async`."""
        if self._actions is None:
            raise RuntimeError("step_wait() called without step_async()")
        obs, rewards, terminated, truncated, infos = self.env.step(self._actions)
        self._actions = None
        dones = terminated | truncated
        out: list[dict[str, Any]] = [{} for _ in range(self.num_envs)]
        if dones.any():
            t = round(time.perf_counter() - self._t_start, 6)
            episode = infos["episode"]
            final_obs = infos["final_obs"]
            for i in np.flatnonzero(dones):
                out[i] = {
                    "TimeLimit.truncated": bool(truncated[i] and not terminated[i]),
                    "terminal_observation": final_obs[i],
                    "episode": {
                        "r": float(episode["r"][i]),
                        "l": int(episode["l"][i]),
                        "t": t,
                    },
                }
        return obs, rewards.astype(np.float32, copy=False), dones, out

    def close(self) -> None:
        """Releases the environment."""
        self.env.close()

    def _indices(self, indices: Any) -> list[int]:
        if indices is None:
            return list(range(self.num_envs))
        items = [indices] if isinstance(indices, (int, np.integer)) else list(indices)
        for i in items:
            if not isinstance(i, (int, np.integer)) or not 0 <= int(i) < self.num_envs:
                raise ValueError(
                    f"`indices` must hold environment indices in [0, {self.num_envs}); got {i!r}"
                )
        return [int(i) for i in items]

    def get_attr(self, attr_name: str, indices: Any = None) -> list[Any]:
        """The batch's attribute `attr_name`, once per index (AttributeError if none)."""
        value = getattr(self.env, attr_name)
        return [value for _ in self._indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: Any = None) -> None:
        """Sets `attr_name` on the batch, i.e. for every environment at once."""
        if sorted(set(self._indices(indices))) != list(range(self.num_envs)):
            raise ValueError(
                f"`indices`: set_attr({attr_name!r}) sets the value for all {self.num_envs} "
                "environments of the batch at once; pass indices=None"
            )
        setattr(self.env, attr_name, value)

    def env_method(
        self, method_name: str, *method_args: Any, indices: Any = None, **method_kwargs: Any
    ) -> list[Any]:
        """Calls the batch's method once and returns its result once per index."""
        targets = self._indices(indices)
        result = getattr(self.env, method_name)(*method_args, **method_kwargs)
        return [result for _ in targets]

    def env_is_wrapped(self, wrapper_class: type, indices: Any = None) -> list[bool]:
        """True for SB3's `Monitor` (and its bases): the adapter writes Monitor's
        `infos[i]["episode"]`, so `evaluate_policy` reads the episode statistics from it.
        False for every other wrapper."""
        wrapped = isinstance(wrapper_class, type) and issubclass(_Sb3Monitor, wrapper_class)
        return [wrapped for _ in self._indices(indices)]

    def get_images(self) -> Sequence[np.ndarray | None]:
        """No rendering: None for every environment."""
        return [None for _ in range(self.num_envs)]


class VecEnv(DroneVecEnv):
    """`num_envs` quadrotor environments as one SB3 `VecEnv` (the keywords of
    `quadbatch.VecEnv`)."""

    gym_class: ClassVar[type[_GymDroneVecEnv]] = _GymVecEnv


class PlanarVecEnv(DroneVecEnv):
    """`num_envs` planar-drone environments as one SB3 `VecEnv` (the keywords of
    `quadbatch.PlanarVecEnv`)."""

    gym_class: ClassVar[type[_GymDroneVecEnv]] = _GymPlanarVecEnv
