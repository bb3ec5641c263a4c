"""`quadbatch.VecEnv` and `quadbatch.PlanarVecEnv`: gymnasium vector environments over
the Rust environments of the quadrotor and of the planar drone.

The Rust side (`quadbatch._quadbatch.RustVecEnv`, `RustPlanarVecEnv`) steps every
environment, applies the autoreset and computes observations, rewards, flags and
episode statistics; this module only turns its arrays into gymnasium's conventions
(spaces, `infos` layout, autoreset metadata, seeding). Both vehicles share one class,
`DroneVecEnv`; the subclasses only name their Rust class. Actions are read in place from
a C-contiguous float32 array of shape `(num_envs, action_dim)`; observations are fresh
arrays that numpy owns, so an array returned by one step is never changed by a later
one.
"""

from __future__ import annotations

import operator
import os
import time
from typing import Any, ClassVar, TypeVar

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode
from gymnasium.vector.utils import batch_space

from quadbatch import _quadbatch

__all__ = [
    "AUTORESET_MODES",
    "DroneVecEnv",
    "PlanarVecEnv",
    "VecEnv",
    "make_hover",
    "make_planar_hover",
    "make_planar_track",
    "make_planar_waypoint",
    "make_track",
    "make_waypoint",
]

#: The Rust config's `autoreset` value for each gymnasium mode.
AUTORESET_MODES: dict[str, AutoresetMode] = {
    "next-step": AutoresetMode.NEXT_STEP,
    "same-step": AutoresetMode.SAME_STEP,
    "disabled": AutoresetMode.DISABLED,
}

_MODE_NAMES = {mode: name for name, mode in AUTORESET_MODES.items()}

_Env = TypeVar("_Env", bound="DroneVecEnv")


def has_rust_env() -> bool:
    """True if the compiled core has the Rust environments (`RustVecEnv`)."""
    return hasattr(_quadbatch, "RustVecEnv")


def _seed_value(seed: Any) -> int | None:
    """`seed` as gymnasium passes it: None, an int, or a list of consecutive ints (the
    seeds `seed + i` of the environments, as vector wrappers hand them out)."""
    if seed is None:
        return None
    if isinstance(seed, (list, tuple)):
        seeds = list(seed)
        if not seeds or any(s != seeds[0] + k for k, s in enumerate(seeds)):
            raise ValueError(
                "`seed` must be an int (environment i uses stream seed + i); "
                f"got a list {seeds[:4]}..."
            )
        seed = seeds[0]
    if isinstance(seed, bool):
        raise ValueError(f"invalid value for `seed`: got {seed!r}, expected an integer")
    try:
        value = operator.index(seed)
    except TypeError:
        raise ValueError(
            f"invalid value for `seed`: got {seed!r} (a {type(seed).__name__}), expected an integer"
        ) from None
    if not 0 <= value < 2**64:
        raise ValueError(
            f"invalid value for `seed`: got {value}, expected an integer in [0, 2**64)"
        )
    return value


def _env_count(num_envs: Any) -> int:
    """`num_envs` as a positive int, or a `ValueError` naming it."""
    if isinstance(num_envs, bool) or not hasattr(num_envs, "__index__"):
        raise ValueError(
            f"invalid value for `num_envs`: got {num_envs!r} (a {type(num_envs).__name__}), "
            "expected an integer of at least 1"
        )
    n = operator.index(num_envs)
    if n < 1:
        raise ValueError(f"invalid value for `num_envs`: got {n}, expected at least 1")
    return n


class DroneVecEnv(gym.vector.VectorEnv):
    """`num_envs` environments of one vehicle stepped together in Rust: what
    `quadbatch.VecEnv` (quadrotors) and `quadbatch.PlanarVecEnv` (planar drones) share.

    Every keyword argument is a field of the vehicle's Rust config (nested tables as
    dicts); `autoreset` may also be a `gymnasium.vector.AutoresetMode`. An unknown key or
    a bad value raises `ValueError` naming it. `from_toml` reads the same fields from
    TOML.

    Observations are float32 `(num_envs, obs_dim)`; actions float32
    `(num_envs, action_dim)` in [-1, 1]. `step` returns `(obs, rewards, terminations,
    truncations, infos)`; `infos["episode"]` (`r`, `l`, `t`, with the `_episode` mask)
    holds the statistics of the episodes that ended in this step, and in same-step mode
    `infos["final_obs"]` (with `_final_obs`) their last observations.

    Seeding: the first `reset()` after construction starts episode 0 of every
    environment from the config's `seed` (or from `reset(seed=s)`'s); a later `reset()`
    without a seed starts each environment's next episode, and `reset(seed=s)` restarts
    the streams, so the same seed gives the same observations.
    """

    #: The compiled class this wraps (`RustVecEnv` or `RustPlanarVecEnv`).
    rust_class: ClassVar[Any] = None
    #: The vehicle, for messages: `"quadrotor"` or `"planar"`.
    vehicle: ClassVar[str] = ""

    metadata: dict[str, Any] = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": []}

    def __init__(self, num_envs: int = 1, render_mode: str | None = None, **config: Any) -> None:
        self._check_build(render_mode)
        mode = config.get("autoreset")
        if isinstance(mode, AutoresetMode):
            config["autoreset"] = _MODE_NAMES[mode]
        self._setup(self.rust_class(_env_count(num_envs), config))

    @classmethod
    def from_toml(cls: type[_Env], text: str | os.PathLike[str], num_envs: int = 1) -> _Env:
        """An environment from a TOML config: `text` is the TOML itself, or a path
        (`pathlib.Path`) to a file holding it."""
        if isinstance(text, os.PathLike):
            with open(text, encoding="utf-8") as f:
                text = f.read()
        if not isinstance(text, str):
            raise ValueError(
                f"invalid value for `text`: got a {type(text).__name__}, "
                "expected TOML text (str) or a path (os.PathLike)"
            )
        env = cls.__new__(cls)
        env._check_build(None)
        env._setup(cls.rust_class.from_toml(_env_count(num_envs), text))
        return env

    def _check_build(self, render_mode: str | None) -> None:
        if not has_rust_env() or self.rust_class is None:
            raise RuntimeError("this build of quadbatch has no Rust environment (RustVecEnv)")
        if render_mode is not None:
            raise ValueError(f"invalid value for `render_mode`: got {render_mode!r}, expected None")

    def _setup(self, rust_env: Any) -> None:
        self._env = rust_env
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
        # The Rust constructor already started episode 0 with the config's seed; the
        # first reset starts it again rather than episode 1.
        self._first_reset = True

    @property
    def rust_env(self) -> Any:
        """The compiled environment this wraps (`quadbatch._quadbatch.RustVecEnv` or
        `RustPlanarVecEnv`)."""
        return self._env

    @property
    def config(self) -> dict[str, Any]:
        """The full Rust config, every default filled in."""
        return self._env.config()

    @property
    def nominal_params(self) -> dict[str, Any]:
        """The nominal physical parameters (the config's `params` or its preset's)."""
        return self._env.nominal_params()

    def reset(
        self,
        *,
        seed: int | list[int] | None = None,
        options: dict[str, Any] | None = None,
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Resets every environment, or those where `options["reset_mask"]` is True.

        `seed` (an int) restarts the environments' random streams, so the same seed
        gives the same observations. The first reset after construction without a
        seed uses the config's `seed`: it yields episode 0, like `reset(seed=config
        seed)`.
        """
        value = _seed_value(seed)
        if value is not None:
            super().reset(seed=value)
        elif self._first_reset:
            value = self._env.seed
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
        obs = self._env.reset(value, mask)
        self._first_reset = False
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
        name = type(self).__name__
        return f"quadbatch.{name}(num_envs={self.num_envs}, task={self.config.get('task')!r})"


class VecEnv(DroneVecEnv):
    """`num_envs` quadrotor environments stepped together in Rust.

    The keywords are the fields of the Rust `EnvConfig` (`task`, `action`, `autoreset`,
    `decimation`, `max_episode_steps`, `seed`, `dt`, `integrator`, `preset`, `backend`,
    and the tables `observation`, `reward`, `termination`, `reset`, `randomize`,
    `limits`, `trajectory` as dicts). See `DroneVecEnv` for the conventions.
    """

    rust_class: ClassVar[Any] = getattr(_quadbatch, "RustVecEnv", None)
    vehicle: ClassVar[str] = "quadrotor"


class PlanarVecEnv(DroneVecEnv):
    """`num_envs` planar-drone environments (the vertical x–y plane, y up, two rotors)
    stepped together in Rust.

    The keywords are the fields of the Rust `PlanarEnvConfig`: those of `EnvConfig` with
    the vectors cut to x and y (`reset.target = [0, 1]`, `termination.bounds = [3, 2]`,
    `limits.rate` a number). Observations have 9 columns by default (`ex ey vx vy
    sin_theta cos_theta omega a0 a1`), actions 2. See `DroneVecEnv` for the conventions.
    """

    rust_class: ClassVar[Any] = getattr(_quadbatch, "RustPlanarVecEnv", None)
    vehicle: ClassVar[str] = "planar"


def _make(cls: type[_Env], task: str, num_envs: int, config: dict[str, Any]) -> _Env:
    config.setdefault("task", task)
    return cls(num_envs, **config)


def make_hover(num_envs: int = 1, **config: Any) -> VecEnv:
    """`quadbatch/Hover-v0`: hold a position."""
    return _make(VecEnv, "hover", num_envs, config)


def make_waypoint(num_envs: int = 1, **config: Any) -> VecEnv:
    """`quadbatch/Waypoint-v0`: fly to a waypoint drawn at each reset."""
    return _make(VecEnv, "waypoint", num_envs, config)


def make_track(num_envs: int = 1, **config: Any) -> VecEnv:
    """`quadbatch/Track-v0`: follow a trajectory."""
    return _make(VecEnv, "track", num_envs, config)


def make_planar_hover(num_envs: int = 1, **config: Any) -> PlanarVecEnv:
    """`quadbatch/PlanarHover-v0`: the planar drone holds a position."""
    return _make(PlanarVecEnv, "hover", num_envs, config)


def make_planar_waypoint(num_envs: int = 1, **config: Any) -> PlanarVecEnv:
    """`quadbatch/PlanarWaypoint-v0`: the planar drone flies to a waypoint drawn at each
    reset."""
    return _make(PlanarVecEnv, "waypoint", num_envs, config)


def make_planar_track(num_envs: int = 1, **config: Any) -> PlanarVecEnv:
    """`quadbatch/PlanarTrack-v0`: the planar drone follows a trajectory in its plane."""
    return _make(PlanarVecEnv, "track", num_envs, config)
