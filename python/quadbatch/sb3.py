"""`quadbatch.sb3.VecEnv`: the Rust environment behind Stable-Baselines3's `VecEnv`.

Importing this module needs `stable-baselines3` (`pip install "./python[sb3]"`); the rest
of the package does not. SB3 resets finished environments in the same step, so the
adapter runs the Rust environment in same-step autoreset mode: a finished environment's
last observation is `infos[i]["terminal_observation"]`, `infos[i]["TimeLimit.truncated"]`
says the episode was cut by the time limit, and `infos[i]["episode"]` (`r`, `l`, `t`)
holds its statistics as SB3's `Monitor` would.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from typing import Any

import numpy as np

try:
    from stable_baselines3.common.vec_env.base_vec_env import VecEnv as _Sb3VecEnv
except ImportError as e:  # pragma: no cover - exercised only without SB3
    raise ImportError("quadbatch.sb3 needs stable-baselines3: pip install stable-baselines3") from e

import gymnasium as gym

from quadbatch.env import VecEnv as _GymVecEnv

__all__ = ["VecEnv"]


class VecEnv(_Sb3VecEnv):
    """`num_envs` quadbatch environments as one SB3 `VecEnv` (keywords as `quadbatch.VecEnv`)."""

    def __init__(self, num_envs: int = 1, **config: Any) -> None:
        mode = config.pop("autoreset", "same-step")
        if mode not in ("same-step", gym.vector.AutoresetMode.SAME_STEP):
            raise ValueError(f"invalid value for `autoreset`: got {mode!r}; SB3 needs 'same-step'")
        self.env = _GymVecEnv(num_envs, autoreset="same-step", **config)
        super().__init__(
            self.env.num_envs, self.env.single_observation_space, self.env.single_action_space
        )
        self._actions: np.ndarray | None = None
        self._episode_start = np.full(self.num_envs, time.perf_counter())

    def reset(self) -> np.ndarray:
        seeds = getattr(self, "_seeds", [None])
        seed = seeds[0] if seeds else None
        obs, _ = self.env.reset(seed=seed)
        if hasattr(self, "_reset_seeds"):
            self._reset_seeds()
        if hasattr(self, "_reset_options"):
            self._reset_options()
        self._episode_start[:] = time.perf_counter()
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.ascontiguousarray(actions, dtype=np.float32).reshape(
            self.num_envs, self.env.action_dim
        )

    def step_wait(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[dict[str, Any]]]:
        if self._actions is None:
            raise RuntimeError("step_wait() called without step_async()")
        obs, rewards, terminated, truncated, infos = self.env.step(self._actions)
        self._actions = None
        dones = terminated | truncated
        out: list[dict[str, Any]] = [{} for _ in range(self.num_envs)]
        if dones.any():
            now = time.perf_counter()
            episode = infos["episode"]
            final_obs = infos.get("final_obs")
            for i in np.flatnonzero(dones):
                info = out[i]
                info["TimeLimit.truncated"] = bool(truncated[i] and not terminated[i])
                if final_obs is not None and final_obs[i] is not None:
                    info["terminal_observation"] = final_obs[i]
                info["episode"] = {
                    "r": float(episode["r"][i]),
                    "l": int(episode["l"][i]),
                    "t": round(now - self._episode_start[i], 6),
                }
            self._episode_start[dones] = now
        return obs, rewards.astype(np.float32, copy=False), dones, out

    def close(self) -> None:
        self.env.close()

    def _indices(self, indices: Any) -> Sequence[int]:
        if indices is None:
            return range(self.num_envs)
        if isinstance(indices, int):
            return [indices]
        return list(indices)

    def get_attr(self, attr_name: str, indices: Any = None) -> list[Any]:
        value = getattr(self.env, attr_name)
        return [value for _ in self._indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: Any = None) -> None:
        setattr(self.env, attr_name, value)

    def env_method(
        self, method_name: str, *method_args: Any, indices: Any = None, **method_kwargs: Any
    ) -> list[Any]:
        result = getattr(self.env, method_name)(*method_args, **method_kwargs)
        return [result for _ in self._indices(indices)]

    def env_is_wrapped(self, wrapper_class: type, indices: Any = None) -> list[bool]:
        return [False for _ in self._indices(indices)]

    def get_images(self) -> Sequence[np.ndarray | None]:
        return [None for _ in range(self.num_envs)]
