"""`quadbatch.VecEnv`: a `gymnasium.vector.VectorEnv` over the Rust environment.

The Rust side (`quadbatch._quadbatch.RustVecEnv`) steps every environment, applies the
autoreset and computes observations, rewards, flags and episode statistics; this module
only turns its arrays into gymnasium's conventions (spaces, `infos` layout, autoreset
metadata). Actions are read in place from a C-contiguous float32 array of shape
`(num_envs, action_dim)`; observations are fresh arrays that numpy owns, so an array
returned by one step is never changed by a later one.
"""

from __future__ import annotations

import time
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode
from gymnasium.vector.utils import batch_space

from quadbatch import _quadbatch

__all__ = ["VecEnv", "AUTORESET_MODES", "make_hover", "make_waypoint", "make_track"]

#: The Rust config's `autoreset` value for each gymnasium mode.
AUTORESET_MODES: dict[str, AutoresetMode] = {
    "next-step": AutoresetMode.NEXT_STEP,
    "same-step": AutoresetMode.SAME_STEP,
    "disabled": AutoresetMode.DISABLED,
}

_MODE_NAMES = {mode: name for name, mode in AUTORESET_MODES.items()}


def has_rust_env() -> bool:
    """True if the compiled core has the Rust environment (`RustVecEnv`)."""
    return hasattr(_quadbatch, "RustVecEnv")


class VecEnv(gym.vector.VectorEnv):
    """`num_envs` quadrotor environments stepped together in Rust.

    Every keyword argument is a field of the Rust `EnvConfig` (`task`, `action`,
    `autoreset`, `decimation`, `max_episode_steps`, `seed`, `dt`, `integrator`, `preset`,
    `backend`, and the tables `observation`, `reward`, `termination`, `reset`,
    `randomize`, `limits`, `trajectory` as dicts); `autoreset` may also be a
    `gymnasium.vector.AutoresetMode`. An unknown key or a bad value raises `ValueError`
    naming it.

    Observations are float32 `(num_envs, obs_dim)`; actions float32
    `(num_envs, action_dim)` in [-1, 1]. `step` returns `(obs, rewards, terminations,
    truncations, infos)`; `infos["episode"]` (`r`, `l`, `t`, with the `_episode` mask)
    holds the statistics of the episodes that ended in this step, and in same-step mode
    `infos["final_obs"]` (with `_final_obs`) their last observations.
    """

    metadata: dict[str, Any] = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": []}

    def __init__(self, num_envs: int = 1, render_mode: str | None = None, **config: Any) -> None:
        if not has_rust_env():
            raise RuntimeError("this build of quadbatch has no Rust environment (RustVecEnv)")
        if render_mode is not None:
            raise ValueError(f"invalid value for `render_mode`: got {render_mode!r}, expected None")
        mode = config.get("autoreset")
        if isinstance(mode, AutoresetMode):
            config["autoreset"] = _MODE_NAMES[mode]
        self._env = _quadbatch.RustVecEnv(int(num_envs), config)
        self.num_envs = self._env.num_envs
        self.obs_dim: int = self._env.obs_dim
        self.action_dim: int = self._env.action_dim
        self.autoreset: str = self._env.autoreset
        self.metadata = {"autoreset_mode": AUTORESET_MODES[self.autoreset], "render_modes": []}
        self.render_mode = None

        low, high = self._env.observation_bounds()
        self.single_observation_space = gym.spaces.Box(low=low, high=high, dtype=np.float32)
        self.single_action_space = gym.spaces.Box(
            low=-1.0, high=1.0, shape=(self.action_dim,), dtype=np.float32
        )
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        #: Names of the observation columns.
        self.observation_names: list[str] = list(self._env.observation_names())
        self._episode_start = np.full(self.num_envs, time.perf_counter())
        # Disabled autoreset: environments whose episode ended and that wait for a
        # reset (Rust repeats their flag; their episode is reported once).
        self._waiting = np.zeros(self.num_envs, dtype=np.bool_)

    @property
    def rust_env(self) -> Any:
        """The compiled environment this wraps (`quadbatch._quadbatch.RustVecEnv`)."""
        return self._env

    @property
    def config(self) -> dict[str, Any]:
        """The full Rust config, every default filled in."""
        return self._env.config()

    def reset(
        self,
        *,
        seed: int | list[int] | None = None,
        options: dict[str, Any] | None = None,
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Resets every environment, or those where `options["reset_mask"]` is True.

        `seed` (an int) reseeds the environments' random streams, so the same seed
        gives the same observations.
        """
        if isinstance(seed, (list, tuple)):
            seeds = list(seed)
            if not seeds or any(s != seeds[0] + k for k, s in enumerate(seeds)):
                raise ValueError(
                    "`seed` must be an int (environment i uses stream seed + i); "
                    f"got a list {seeds[:4]}..."
                )
            seed = seeds[0]
        if seed is not None:
            seed = int(seed)
            super().reset(seed=seed)
        mask = None
        if options:
            unknown = set(options) - {"reset_mask"}
            if unknown:
                raise ValueError(
                    f"unknown reset option(s) {sorted(unknown)}; expected 'reset_mask'"
                )
            if options.get("reset_mask") is not None:
                mask = np.ascontiguousarray(options["reset_mask"], dtype=np.bool_)
                if mask.shape != (self.num_envs,):
                    raise ValueError(
                        f"`reset_mask` must have shape ({self.num_envs},); got shape {mask.shape}"
                    )
        obs = self._env.reset(seed, mask)
        now = time.perf_counter()
        if mask is None:
            self._episode_start[:] = now
            self._waiting[:] = False
        else:
            self._episode_start[mask] = now
            self._waiting[mask] = False
        return obs, {}

    def step(
        self, actions: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        """One step of every environment; `actions` float32 `(num_envs, action_dim)`."""
        (
            obs,
            rewards,
            terminations,
            truncations,
            final_obs,
            has_final_obs,
            episode_return,
            episode_length,
            reason,
        ) = self._env.step(actions)
        infos: dict[str, Any] = {}
        done = terminations | truncations
        if self.autoreset == "disabled":
            ended = done & ~self._waiting
            self._waiting |= done
            done = ended
        if done.any():
            now = time.perf_counter()
            infos["episode"] = {
                "r": np.where(done, episode_return, np.float32(0.0)),
                "l": np.where(done, episode_length, np.uint32(0)).astype(np.int32),
                "t": np.where(done, np.round(now - self._episode_start, 6), 0.0),
            }
            infos["_episode"] = done
            infos["reason"] = reason
            infos["_reason"] = done
            self._episode_start[done] = now
            if has_final_obs.any():
                rows = np.full(self.num_envs, None, dtype=object)
                for i in np.flatnonzero(has_final_obs):
                    rows[i] = final_obs[i]
                infos["final_obs"] = rows
                infos["_final_obs"] = has_final_obs
                infos["final_info"] = {}
                infos["_final_info"] = has_final_obs
        return obs, rewards, terminations, truncations, infos

    def close_extras(self, **kwargs: Any) -> None:
        """Nothing to release: the Rust environment is freed with this object."""

    def __repr__(self) -> str:
        return f"quadbatch.VecEnv(num_envs={self.num_envs}, task={self.config.get('task')!r})"


def make_hover(num_envs: int = 1, **config: Any) -> VecEnv:
    """`quadbatch/Hover-v0`: hold a position."""
    config.setdefault("task", "hover")
    return VecEnv(num_envs, **config)


def make_waypoint(num_envs: int = 1, **config: Any) -> VecEnv:
    """`quadbatch/Waypoint-v0`: fly to a waypoint drawn at each reset."""
    config.setdefault("task", "waypoint")
    return VecEnv(num_envs, **config)


def make_track(num_envs: int = 1, **config: Any) -> VecEnv:
    """`quadbatch/Track-v0`: follow a trajectory."""
    config.setdefault("task", "track")
    return VecEnv(num_envs, **config)
