"""The seeding rule of both gymnasium environments (quadbatch.VecEnv and
quadbatch.PlanarVecEnv): the first reset after construction yields episode 0 of the
config's seed (or of the seed given), the same seed gives identical observations, a
different seed different ones; bad seeds raise ValueError naming `seed`."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

import quadbatch
from quadbatch import _quadbatch

pytestmark = pytest.mark.skipif(
    not quadbatch.has_rust_env(), reason="this build of quadbatch has no Rust environment"
)

VEHICLES = [
    pytest.param(quadbatch.VecEnv, id="quadrotor"),
    pytest.param(quadbatch.PlanarVecEnv, id="planar"),
]


def episodes(env: quadbatch.DroneVecEnv) -> list[int]:
    """Episodes each environment started since its streams were seeded."""
    return [env.rust_env.episodes_started(i) for i in range(env.num_envs)]


def rollout(env: quadbatch.DroneVecEnv, seed: int | None, steps: int = 12) -> list[np.ndarray]:
    obs, _ = env.reset(seed=seed)
    out = [obs]
    rng = np.random.default_rng(123)
    for _ in range(steps):
        actions = rng.uniform(-0.3, 0.3, size=(env.num_envs, env.action_dim))
        o, r, *_ = env.step(actions.astype(np.float32))
        out.extend([o, r])
    return out


def assert_same(a: list[np.ndarray], b: list[np.ndarray]) -> None:
    assert len(a) == len(b)
    for x, y in zip(a, b):
        np.testing.assert_array_equal(x, y)


@pytest.mark.parametrize("cls", VEHICLES)
def test_first_reset_yields_episode_zero_of_the_config_seed(cls: Any) -> None:
    env = cls(8, seed=5)
    obs, _ = env.reset()
    assert episodes(env) == [1] * 8  # episode 0 running, not episode 1
    # ... the episode `reset(seed=5)` starts, on a fresh env and on this one.
    np.testing.assert_array_equal(obs, cls(8).reset(seed=5)[0])
    np.testing.assert_array_equal(obs, env.reset(seed=5)[0])
    # The next unseeded reset starts episode 1.
    second, _ = env.reset()
    assert episodes(env) == [2] * 8
    assert not np.array_equal(second, obs)
    # The raw Rust env keeps the library's rule: built already reset (episode 0), so
    # its first unseeded reset starts episode 1.
    raw = cls.rust_class(8, {"seed": 5})
    np.testing.assert_array_equal(raw.reset(None, None), second)


@pytest.mark.parametrize("cls", VEHICLES)
def test_first_reset_with_a_seed_yields_episode_zero_of_that_seed(cls: Any) -> None:
    env = cls(8, seed=5)
    obs, _ = env.reset(seed=9)
    assert episodes(env) == [1] * 8
    assert env.rust_env.seed == 9
    np.testing.assert_array_equal(obs, cls(8, seed=9).reset()[0])


@pytest.mark.parametrize("cls", VEHICLES)
def test_same_seed_same_observations_different_seed_different(cls: Any) -> None:
    config = {"max_episode_steps": 5}
    a = rollout(cls(16, **config), seed=7)
    assert_same(a, rollout(cls(16, **config), seed=7))
    assert_same(a, rollout(cls(16, seed=7, **config), seed=None))  # the config's seed
    env = cls(16, **config)
    assert_same(rollout(env, seed=7), rollout(env, seed=7))  # one env reseeded
    b = rollout(cls(16, **config), seed=8)
    assert not np.array_equal(a[0], b[0])
    # Environment i draws from stream seed + i: a list of those seeds is the same seed.
    c = cls(16, **config)
    np.testing.assert_array_equal(c.reset(seed=list(range(7, 23)))[0], a[0])


@pytest.mark.parametrize("cls", VEHICLES)
def test_construction_and_steps_before_the_first_reset_do_not_shift_episodes(
    cls: Any,
) -> None:
    env = cls(4, seed=3)
    env.step(np.zeros((4, env.action_dim), dtype=np.float32))
    obs, _ = env.reset()
    np.testing.assert_array_equal(obs, cls(4).reset(seed=3)[0])


@pytest.mark.parametrize("cls", VEHICLES)
@pytest.mark.parametrize("seed", [-1, 2**64, 1.5, "3", True, [1, 3], []])
def test_bad_seed_raises_value_error_naming_it(cls: Any, seed: Any) -> None:
    env = cls(2)
    with pytest.raises(ValueError, match="seed"):
        env.reset(seed=seed)
    with pytest.raises(ValueError, match="seed"):
        env.rust_env.reset(seed if not isinstance(seed, list) else 1.5, None)


def test_numpy_integer_seeds_pass() -> None:
    env = quadbatch.PlanarVecEnv(3)
    np.testing.assert_array_equal(env.reset(seed=np.uint64(4))[0], env.reset(seed=4)[0])


def test_raw_env_seed_bounds() -> None:
    raw = _quadbatch.RustPlanarVecEnv(2, {})
    raw.reset(2**64 - 1, None)
    assert raw.seed == 2**64 - 1
