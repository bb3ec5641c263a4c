"""quadbatch.VecEnv: gymnasium conventions, agreement with the Rust environment,
autoreset modes, seeding, zero-copy safety and errors."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from overlap import step_in_two_threads

import quadbatch
from quadbatch import _quadbatch

pytestmark = pytest.mark.skipif(
    not quadbatch.has_rust_env(), reason="this build of quadbatch has no Rust environment"
)


def random_actions(rng: np.random.Generator, n: int, a: int) -> np.ndarray:
    return rng.uniform(-1.0, 1.0, size=(n, a)).astype(np.float32)


def zero_actions(env: quadbatch.VecEnv) -> np.ndarray:
    return np.zeros((env.num_envs, env.action_dim), dtype=np.float32)


# -- agreement with the Rust environment ---------------------------------------------


@pytest.mark.parametrize("autoreset", ["next-step", "same-step"])
def test_python_env_matches_rust_env(autoreset: str) -> None:
    n, steps = 64, 60
    config = {"max_episode_steps": 25, "autoreset": autoreset, "seed": 11}
    rust = _quadbatch.RustVecEnv(n, config)
    env = quadbatch.VecEnv(n, **config)
    obs_r = rust.reset(11, None)
    obs_p, _ = env.reset(seed=11)
    np.testing.assert_array_equal(obs_r, obs_p)
    rng = np.random.default_rng(0)
    for _ in range(steps):
        actions = random_actions(rng, n, env.action_dim) * 0.3
        r = rust.step(actions)
        obs, rewards, term, trunc, infos = env.step(actions)
        np.testing.assert_array_equal(r[0], obs)
        np.testing.assert_array_equal(r[1], rewards)
        np.testing.assert_array_equal(r[2], term)
        np.testing.assert_array_equal(r[3], trunc)
        done = term | trunc
        if done.any():
            np.testing.assert_array_equal(infos["_episode"], done)
            np.testing.assert_array_equal(infos["episode"]["r"][done], r[6][done])
            np.testing.assert_array_equal(infos["episode"]["l"][done], r[7][done])
        if autoreset == "same-step" and r[5].any():
            for i in np.flatnonzero(r[5]):
                np.testing.assert_array_equal(infos["final_obs"][i], r[4][i])
            np.testing.assert_array_equal(infos["_final_obs"], r[5])


# -- spaces, dtypes, shapes -----------------------------------------------------------


@pytest.mark.parametrize("num_envs", [1, 4096])
def test_spaces_contain_every_observation(num_envs: int) -> None:
    env = quadbatch.VecEnv(num_envs, max_episode_steps=20)
    d, a = env.obs_dim, env.action_dim
    assert env.single_observation_space.shape == (d,)
    assert env.single_observation_space.dtype == np.float32
    assert env.single_action_space.shape == (a,)
    assert env.single_action_space.dtype == np.float32
    assert np.all(env.single_action_space.low == -1.0) and np.all(
        env.single_action_space.high == 1.0
    )
    assert env.observation_space.shape == (num_envs, d)
    assert env.action_space.shape == (num_envs, a)
    assert len(env.observation_names) == d
    obs, info = env.reset(seed=1)
    assert isinstance(info, dict)
    assert obs.shape == (num_envs, d) and obs.dtype == np.float32
    assert env.observation_space.contains(obs)
    rng = np.random.default_rng(1)
    for _ in range(30):
        obs, rewards, term, trunc, infos = env.step(random_actions(rng, num_envs, a))
        assert obs.shape == (num_envs, d) and obs.dtype == np.float32
        assert rewards.shape == (num_envs,) and rewards.dtype == np.float32
        assert term.shape == trunc.shape == (num_envs,)
        assert term.dtype == trunc.dtype == np.bool_
        assert env.observation_space.contains(obs), "an observation left the observation space"
        assert env.single_observation_space.contains(obs[0])
        assert np.all(np.isfinite(rewards))


def test_action_space_samples_step() -> None:
    env = quadbatch.VecEnv(8)
    env.reset(seed=0)
    env.action_space.seed(0)
    obs, *_ = env.step(env.action_space.sample())
    assert obs.shape == (8, env.obs_dim)


# -- autoreset ------------------------------------------------------------------------


def test_next_step_autoreset() -> None:
    env = quadbatch.VecEnv(4, autoreset="next-step", max_episode_steps=5)
    assert env.metadata["autoreset_mode"] == gym.vector.AutoresetMode.NEXT_STEP
    env.reset(seed=2)
    zeros = zero_actions(env)
    for _k in range(4):
        _, _, term, trunc, infos = env.step(zeros)
        assert not trunc.any() and not term.any() and "episode" not in infos
    last, _, term, trunc, infos = env.step(zeros)
    assert trunc.all() and not term.any()
    np.testing.assert_array_equal(infos["_episode"], [True] * 4)
    np.testing.assert_array_equal(infos["episode"]["l"], [5] * 4)
    assert "final_obs" not in infos
    # The step after the end: the reset observation, reward 0, both flags False.
    obs, rewards, term, trunc, infos = env.step(zeros)
    np.testing.assert_array_equal(rewards, np.zeros(4, dtype=np.float32))
    assert not term.any() and not trunc.any()
    assert "episode" not in infos
    assert not np.array_equal(obs, last)
    # ... and the episode runs its full length again.
    for _k in range(4):
        _, _, term, trunc, _ = env.step(zeros)
        assert not trunc.any()
    _, _, _, trunc, _ = env.step(zeros)
    assert trunc.all()


def test_same_step_autoreset_keeps_final_obs() -> None:
    env = quadbatch.VecEnv(4, autoreset="same-step", max_episode_steps=5)
    assert env.metadata["autoreset_mode"] == gym.vector.AutoresetMode.SAME_STEP
    rust = _quadbatch.RustVecEnv(4, {"autoreset": "next-step", "max_episode_steps": 5})
    env.reset(seed=2)
    rust.reset(2, None)
    zeros = zero_actions(env)
    for _ in range(4):
        env.step(zeros)
        rust.step(zeros)
    obs, rewards, term, trunc, infos = env.step(zeros)
    last_rust = rust.step(zeros)[0]
    assert trunc.all()
    assert infos["_final_obs"].all()
    assert infos["final_obs"].dtype == object and infos["final_obs"].shape == (4,)
    final = np.stack(list(infos["final_obs"]))
    np.testing.assert_array_equal(final, last_rust)  # the episode's true last observation
    assert not np.array_equal(obs, final)  # obs is already the next episode's first
    np.testing.assert_array_equal(infos["episode"]["l"], [5] * 4)
    obs2, rewards2, term2, trunc2, _ = env.step(zeros)
    assert not trunc2.any() and not term2.any()


def test_disabled_autoreset_waits_for_reset() -> None:
    env = quadbatch.VecEnv(3, autoreset=gym.vector.AutoresetMode.DISABLED, max_episode_steps=2)
    assert env.metadata["autoreset_mode"] == gym.vector.AutoresetMode.DISABLED
    assert env.config["autoreset"] == "disabled"
    env.reset(seed=0)
    zeros = zero_actions(env)
    env.step(zeros)
    last, _, _, trunc, infos = env.step(zeros)
    assert trunc.all() and infos["_episode"].all()
    # Until reset: the same observation, reward 0, the flag kept, the episode reported once.
    obs, rewards, _, trunc, infos = env.step(zeros)
    np.testing.assert_array_equal(obs, last)
    np.testing.assert_array_equal(rewards, np.zeros(3, dtype=np.float32))
    assert trunc.all() and "episode" not in infos
    env.reset(options={"reset_mask": np.array([True, False, False])})
    _, _, _, trunc, infos = env.step(zeros)
    np.testing.assert_array_equal(trunc, [False, True, True])
    assert "episode" not in infos
    _, _, _, trunc, infos = env.step(zeros)
    np.testing.assert_array_equal(infos["_episode"], [True, False, False])


def test_reset_mask_resets_only_marked_envs() -> None:
    env = quadbatch.VecEnv(6)
    env.reset(seed=4)
    rng = np.random.default_rng(4)
    for _ in range(5):
        obs, *_ = env.step(random_actions(rng, 6, env.action_dim) * 0.2)
    mask = np.array([True, False, True, False, False, False])
    after, _ = env.reset(options={"reset_mask": mask})
    np.testing.assert_array_equal(after[~mask], obs[~mask])
    assert not np.array_equal(after[mask], obs[mask])
    with pytest.raises(ValueError, match=r"\(6,\)"):
        env.reset(options={"reset_mask": np.ones(5, dtype=bool)})
    with pytest.raises(ValueError, match="reset_mask"):
        env.reset(options={"mask": mask})


# -- make_vec, seeding -----------------------------------------------------------------


def test_make_vec() -> None:
    env = gym.make_vec("quadbatch/Hover-v0", num_envs=4096)
    assert env.num_envs == 4096
    assert isinstance(env.unwrapped, quadbatch.VecEnv)
    assert isinstance(env.metadata["autoreset_mode"], gym.vector.AutoresetMode)
    obs, _ = env.reset(seed=0)
    assert obs.shape == (4096, env.single_observation_space.shape[0])
    env.close()
    for env_id, task in [("quadbatch/Waypoint-v0", "waypoint"), ("quadbatch/Track-v0", "track")]:
        env = gym.make_vec(env_id, num_envs=8, max_episode_steps=50)
        assert env.unwrapped.config["task"] == task
        assert env.unwrapped.config["max_episode_steps"] == 50
        env.reset(seed=0)
        env.step(zero_actions(env.unwrapped))


def rollout(env: quadbatch.VecEnv, seed: int, steps: int = 20) -> list[np.ndarray]:
    obs, _ = env.reset(seed=seed)
    out = [obs]
    rng = np.random.default_rng(123)
    for _ in range(steps):
        o, r, *_ = env.step(random_actions(rng, env.num_envs, env.action_dim) * 0.3)
        out.extend([o, r])
    return out


def test_seeding_reproduces() -> None:
    a = rollout(quadbatch.VecEnv(16, max_episode_steps=8), seed=7)
    b = rollout(quadbatch.VecEnv(16, max_episode_steps=8), seed=7)
    for x, y in zip(a, b):
        np.testing.assert_array_equal(x, y)
    env = quadbatch.VecEnv(16, max_episode_steps=8)
    c = rollout(env, seed=7)
    d = rollout(env, seed=7)  # the same env reseeded
    for x, y in zip(c, d):
        np.testing.assert_array_equal(x, y)
    e = rollout(quadbatch.VecEnv(16, max_episode_steps=8), seed=8)
    assert not np.array_equal(a[0], e[0])


# -- zero copy and safety -------------------------------------------------------------


def test_returned_obs_are_never_changed_later() -> None:
    env = quadbatch.VecEnv(32, max_episode_steps=4)
    first, _ = env.reset(seed=0)
    kept = [(first, first.copy())]
    rng = np.random.default_rng(0)
    for _ in range(10):
        obs, rewards, *_ = env.step(random_actions(rng, 32, env.action_dim))
        kept.append((obs, obs.copy()))
        kept.append((rewards, rewards.copy()))
    env.reset(seed=1)
    for array, copy in kept:
        np.testing.assert_array_equal(array, copy)
    assert first.flags["C_CONTIGUOUS"] and first.flags["WRITEABLE"]


def test_bad_actions_raise_value_error_with_expected_shape() -> None:
    env = quadbatch.VecEnv(4)
    env.reset(seed=0)
    a = env.action_dim
    expected = rf"\(4, {a}\).*float32"
    good = np.zeros((4, a), dtype=np.float32)
    bad: list[Any] = [
        good.astype(np.float64),  # dtype
        good.astype(np.float16),
        good.astype(">f4"),  # byte order
        np.zeros((4, a + 1), dtype=np.float32),  # shape
        np.zeros((3, a), dtype=np.float32),
        np.zeros(4 * a, dtype=np.float32),
        np.asfortranarray(np.zeros((4, a), dtype=np.float32)),  # order
        np.zeros((4, 2 * a), dtype=np.float32)[:, ::2],  # strided view
        good.tolist(),  # not an array
    ]
    for actions in bad:
        with pytest.raises(ValueError, match=expected):
            env.step(actions)
    env.step(good)  # still usable


def test_nan_action_terminates_only_that_env() -> None:
    env = quadbatch.VecEnv(8)
    env.reset(seed=0)
    actions = zero_actions(env)
    actions[3, 0] = np.nan
    obs, rewards, term, trunc, infos = env.step(actions)
    expected = np.zeros(8, dtype=bool)
    expected[3] = True
    np.testing.assert_array_equal(term, expected)
    assert not trunc.any()
    assert (
        _quadbatch.REASON_NAMES[infos["reason"][3]] == "invalid-action" or infos["reason"][3] == 5
    )
    assert np.all(np.isfinite(obs)), "a NaN action must not leak NaN into observations"
    assert np.all(np.isfinite(rewards))
    # The others keep flying.
    _, _, term, _, _ = env.step(zero_actions(env))
    assert not term[np.arange(8) != 3].any()


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"task": "fly"}, "task"),
        ({"action": "joystick"}, "action"),
        ({"autoreset": "sometimes"}, "autoreset"),
        ({"decimation": 0}, "decimation"),
        ({"max_episode_steps": "long"}, "max_episode_steps"),
        ({"reward": {"bogus": 1.0}}, "bogus"),
        ({"no_such_key": 1}, "no_such_key"),
        ({"dt": -0.01}, "dt"),
        ({"backend": "tpu"}, "backend"),
    ],
)
def test_bad_config_raises_value_error_naming_the_field(kwargs: dict, field: str) -> None:
    with pytest.raises(ValueError, match=field):
        quadbatch.VecEnv(4, **kwargs)


def test_bad_num_envs() -> None:
    with pytest.raises(ValueError, match="num_envs"):
        quadbatch.VecEnv(0)


def test_torch_style_consumers_see_plain_arrays() -> None:
    env = quadbatch.VecEnv(4)
    obs, _ = env.reset(seed=0)
    view = np.asarray(obs)
    assert view is obs or np.shares_memory(view, obs)
    assert obs.__array_interface__["typestr"] == "<f4"


# -- the GIL -------------------------------------------------------------------------


def test_two_threads_stepping_two_envs_overlap() -> None:
    """Thread A makes long env steps (many physics steps per call); thread B steps its
    own env in a loop and records the time after each step. With the GIL held during A's
    call, B could not read the clock inside it; its records in the middle of A's calls
    show both made progress together."""
    a = quadbatch.VecEnv(4096, decimation=400, max_episode_steps=10_000)
    b = quadbatch.VecEnv(16)
    a.reset(seed=0)
    b.reset(seed=0)
    actions_a, actions_b = zero_actions(a), zero_actions(b)
    run = step_in_two_threads(lambda: a.step(actions_a), lambda: b.step(actions_b), long_for_s=1.0)
    inside = run.inside()
    assert run.windows and run.b_times
    assert inside >= 3, (
        f"{inside} of B's {len(run.b_times)} steps fell inside A's {len(run.windows)} calls"
    )
