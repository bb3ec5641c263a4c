"""quadbatch.sb3.VecEnv against Stable-Baselines3's VecEnv interface and wrappers
(skipped without stable-baselines3)."""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field
from typing import Any

import gymnasium as gym
import numpy as np
import pytest

import quadbatch
from quadbatch import _quadbatch

pytestmark = pytest.mark.skipif(
    not quadbatch.has_rust_env(), reason="this build of quadbatch has no Rust environment"
)

pytest.importorskip(
    "stable_baselines3", reason="stable-baselines3 is not installed (pip install './python[sb3]')"
)

from stable_baselines3.common.monitor import Monitor  # noqa: E402
from stable_baselines3.common.running_mean_std import RunningMeanStd  # noqa: E402
from stable_baselines3.common.utils import check_for_correct_spaces  # noqa: E402
from stable_baselines3.common.vec_env import (  # noqa: E402
    VecCheckNan,
    VecMonitor,
    VecNormalize,
)
from stable_baselines3.common.vec_env.base_vec_env import VecEnv as Sb3VecEnv  # noqa: E402

from quadbatch.sb3 import VecEnv  # noqa: E402

#: Crazyflie: the collective action that holds hover (4 T_max / m = 2.25 g).
HOVER = 2.0 / 2.25 - 1.0
TIME_LIMIT = 40
TIME_LIMIT_CODE = list(_quadbatch.REASON_NAMES).index("time-limit")


def mixed_actions(n: int) -> np.ndarray:
    """Even environments cut the thrust (they fall and crash within 0.6 s, 30 steps);
    odd ones hold the hover thrust with zero body rates (they last past 40 steps)."""
    actions = np.zeros((n, 4), dtype=np.float32)
    actions[0::2, 0] = -1.0
    actions[1::2, 0] = HOVER
    return actions


@dataclass
class Ended:
    """One episode end the adapter reported, next to what the test saw itself."""

    env: int
    info: dict[str, Any]
    returned_obs: np.ndarray  # the adapter's obs row at that step (the next episode's)
    twin_obs: np.ndarray  # the disabled-autoreset twin's obs row (the episode's last)
    twin_reason: int
    rewards_seen: np.float32  # sum of the rewards the adapter returned for the episode
    steps_seen: int


@dataclass
class Rollout:
    ended: list[Ended] = field(default_factory=list)


def mixed_rollout(n: int = 16, steps: int = 100, seed: int = 5) -> Rollout:
    """Steps the adapter and a twin `quadbatch.VecEnv` in disabled-autoreset mode (which
    returns an episode's last observation as its `obs` and waits for a masked reset)
    with the same seed and actions, resetting the twin wherever an episode ended."""
    config: dict[str, Any] = {"max_episode_steps": TIME_LIMIT, "seed": seed}
    venv = VecEnv(n, **config)
    twin = quadbatch.VecEnv(n, autoreset="disabled", **config)
    venv.seed(seed)
    obs = venv.reset()
    twin_obs, _ = twin.reset(seed=seed)
    np.testing.assert_array_equal(obs, twin_obs)
    actions = mixed_actions(n)
    returns = np.zeros(n, dtype=np.float32)
    lengths = np.zeros(n, dtype=np.int64)
    out = Rollout()
    for _ in range(steps):
        obs, rewards, dones, infos = venv.step(actions)
        twin_obs, twin_rewards, term, trunc, twin_infos = twin.step(actions)
        assert obs.dtype == np.float32 and rewards.dtype == np.float32
        assert dones.dtype == np.bool_ and len(infos) == n
        np.testing.assert_array_equal(rewards, twin_rewards)
        np.testing.assert_array_equal(dones, term | trunc)
        returns += rewards
        lengths += 1
        for i in range(n):
            if dones[i]:
                out.ended.append(
                    Ended(
                        i,
                        infos[i],
                        obs[i].copy(),
                        twin_obs[i].copy(),
                        int(twin_infos["reason"][i]),
                        returns[i].copy(),
                        int(lengths[i]),
                    )
                )
            else:
                assert infos[i] == {}
        returns[dones] = 0.0
        lengths[dones] = 0
        if dones.any():
            twin_obs, _ = twin.reset(options={"reset_mask": dones})
        # Between ends, the twin (reset by mask) and the adapter (reset in the step) are
        # in the same state: the same episode draws.
        np.testing.assert_array_equal(obs, twin_obs)
    return out


# -- the VecEnv interface ------------------------------------------------------------


def test_is_an_sb3_vec_env_with_the_gymnasium_envs_spaces() -> None:
    venv = VecEnv(8, max_episode_steps=5)
    gym_env = quadbatch.VecEnv(8)
    assert isinstance(venv, Sb3VecEnv)
    assert venv.num_envs == 8
    # What SB3 checks when a saved model is loaded onto an env.
    check_for_correct_spaces(venv, gym_env.single_observation_space, gym_env.single_action_space)
    other = quadbatch.VecEnv(8, observation={"attitude": "quaternion"})
    with pytest.raises(ValueError, match="Observation spaces do not match"):
        check_for_correct_spaces(venv, other.single_observation_space, venv.action_space)
    assert venv.observation_space.shape == (22,)
    assert venv.action_space == gym.spaces.Box(-1.0, 1.0, (4,), np.float32)
    assert venv.render_mode is None and venv.get_images() == [None] * 8
    obs = venv.reset()
    assert obs.shape == (8, 22) and obs.dtype == np.float32
    rng = np.random.default_rng(0)
    for _ in range(12):
        assert all(venv.observation_space.contains(row) for row in obs)
        obs, _, _, _ = venv.step(rng.uniform(-1, 1, (8, 4)))  # float64 is accepted
    venv.close()


def test_terminal_observation_is_the_rust_envs_last_observation() -> None:
    ended = mixed_rollout().ended
    assert len(ended) > 16  # every environment ended at least once, many twice
    for e in ended:
        terminal = e.info["terminal_observation"]
        assert terminal.shape == (22,) and terminal.dtype == np.float32
        np.testing.assert_array_equal(terminal, e.twin_obs)
        assert not np.array_equal(terminal, e.returned_obs)


def test_time_limit_truncated_exactly_for_time_limit_ends() -> None:
    ended = mixed_rollout().ended
    crashed = [e for e in ended if e.env % 2 == 0]
    timed_out = [e for e in ended if e.env % 2 == 1]
    assert crashed and timed_out
    for e in ended:
        assert e.info["TimeLimit.truncated"] is (e.twin_reason == TIME_LIMIT_CODE)
    for e in crashed:
        assert e.info["TimeLimit.truncated"] is False and e.steps_seen < TIME_LIMIT
        assert _quadbatch.REASON_NAMES[e.twin_reason] == "crashed"
    for e in timed_out:
        assert e.info["TimeLimit.truncated"] is True and e.steps_seen == TIME_LIMIT


def test_episode_statistics_are_the_rewards_the_test_saw() -> None:
    ended = mixed_rollout().ended
    for e in ended:
        episode = e.info["episode"]
        assert set(episode) == {"r", "l", "t"}
        assert isinstance(episode["r"], float) and isinstance(episode["l"], int)
        np.testing.assert_allclose(episode["r"], e.rewards_seen, rtol=1e-6)
        assert episode["l"] == e.steps_seen
        assert episode["t"] >= 0.0
    # `t` is Monitor's: seconds since the start, never decreasing from one end to the next.
    times = [e.info["episode"]["t"] for e in ended]
    assert times == sorted(times)
    # The crash penalty (10) shows in the crashed episodes' returns.
    crashed = [e.info["episode"]["r"] for e in ended if e.env % 2 == 0]
    assert max(crashed) < 30 - 10


def test_seed_reproduces_and_matches_the_gymnasium_env() -> None:
    a, b, c = VecEnv(4), VecEnv(4), VecEnv(4)
    assert a.seed(11) == [11, 12, 13, 14]  # SB3's per-environment seeds
    b.seed(11)
    c.seed(12)
    first = a.reset()
    np.testing.assert_array_equal(first, b.reset())
    assert not np.array_equal(first, c.reset())
    gym_env = quadbatch.VecEnv(4)
    np.testing.assert_array_equal(first, gym_env.reset(seed=11)[0])
    # The seed is used once: the next reset continues the streams.
    second = a.reset()
    assert not np.array_equal(first, second)
    np.testing.assert_array_equal(second, gym_env.reset()[0])


def test_set_options_passes_a_reset_mask_once() -> None:
    venv = VecEnv(4)
    venv.seed(2)
    venv.reset()
    obs, *_ = venv.step(np.zeros((4, 4), dtype=np.float32))
    venv.set_options({"reset_mask": np.array([True, False, False, False])})
    after = venv.reset()
    np.testing.assert_array_equal(after[1:], obs[1:])
    assert not np.array_equal(after[0], obs[0])
    assert not np.array_equal(venv.reset()[1:], obs[1:])  # options used once
    venv.set_options({"mask": True})
    with pytest.raises(ValueError, match="reset_mask"):
        venv.reset()


def test_get_attr_set_attr_env_method() -> None:
    venv = VecEnv(4)
    names = venv.env.observation_names
    assert venv.get_attr("observation_names") == [names] * 4
    assert venv.get_attr("num_envs", indices=[1, 3]) == [4, 4]
    assert venv.get_attr("num_envs", indices=2) == [4]
    assert venv.has_attr("observation_names") and not venv.has_attr("no_such_attribute")
    with pytest.raises(AttributeError):
        venv.get_attr("no_such_attribute")
    with pytest.raises(ValueError, match="indices"):
        venv.get_attr("num_envs", indices=[4])
    venv.set_attr("note", "batch")
    assert venv.get_attr("note") == ["batch"] * 4
    with pytest.raises(ValueError, match="indices"):
        venv.set_attr("note", "one", indices=[0])
    # A method acts on the whole batch, once: reset(seed=3) of the gymnasium env.
    results = venv.env_method("reset", seed=3, indices=[0, 1])
    assert len(results) == 2
    np.testing.assert_array_equal(results[0][0], quadbatch.VecEnv(4).reset(seed=3)[0])
    with pytest.raises(ValueError, match="indices"):
        venv.env_method("reset", indices=[-1])


def test_claims_monitor_so_evaluate_policy_reads_raw_episodes() -> None:
    from stable_baselines3.common.evaluation import evaluate_policy

    venv = VecEnv(6, max_episode_steps=TIME_LIMIT)
    assert venv.env_is_wrapped(Monitor) == [True] * 6
    assert venv.env_is_wrapped(gym.Wrapper, indices=[0]) == [True]  # Monitor's base
    assert venv.env_is_wrapped(gym.wrappers.TimeLimit) == [False] * 6
    # Scaled rewards on the way out: evaluate_policy must still report the raw
    # returns, which it reads from the episode statistics of a Monitor-wrapped env.
    scaled = VecNormalize(venv, norm_obs=False, norm_reward=True)

    class Policy:
        def predict(self, obs: np.ndarray, *args: Any, **kwargs: Any) -> tuple[Any, None]:
            return mixed_actions(len(obs)), None

    scaled.seed(1)  # used by evaluate_policy's reset
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no "not wrapped with a Monitor" warning
        returns, lengths = evaluate_policy(
            Policy(),  # type: ignore[arg-type]
            scaled,
            n_eval_episodes=6,
            return_episode_rewards=True,
        )
    # Each environment's first episode: the test's own rollout of the same seed.
    gym_env = quadbatch.VecEnv(6, max_episode_steps=TIME_LIMIT, seed=1, autoreset="disabled")
    gym_env.reset(seed=1)
    total = np.zeros(6, dtype=np.float32)
    count = np.zeros(6, dtype=np.int64)
    alive = np.ones(6, dtype=bool)
    while alive.any():
        _, rewards, term, trunc, _ = gym_env.step(mixed_actions(6))
        total[alive] += rewards[alive]
        count[alive] += 1
        alive &= ~(term | trunc)
    assert isinstance(returns, list) and isinstance(lengths, list)
    np.testing.assert_allclose(sorted(returns), sorted(total.tolist()), rtol=1e-6)
    assert sorted(lengths) == sorted(count.tolist())


# -- SB3's wrappers ------------------------------------------------------------------


def test_vec_monitor_episode_sums_equal_the_adapters() -> None:
    venv = VecEnv(16, max_episode_steps=TIME_LIMIT, seed=5)
    with pytest.warns(UserWarning, match="Monitor"):
        monitor = VecMonitor(venv)
    monitor.seed(5)
    monitor.reset()
    theirs: list[tuple[float, int]] = []
    for _ in range(100):
        _, _, dones, infos = monitor.step(mixed_actions(16))
        theirs += [
            (float(infos[i]["episode"]["r"]), int(infos[i]["episode"]["l"]))
            for i in np.flatnonzero(dones)
        ]
    ours = [
        (e.info["episode"]["r"], e.info["episode"]["l"]) for e in mixed_rollout(16, 100, 5).ended
    ]
    assert len(theirs) == len(ours) > 16
    np.testing.assert_allclose([r for r, _ in theirs], [r for r, _ in ours], rtol=1e-6)
    assert [n for _, n in theirs] == [n for _, n in ours]


def test_vec_normalize_normalizes_terminal_observations_too() -> None:
    raw = VecEnv(16, max_episode_steps=TIME_LIMIT, seed=5)
    norm = VecNormalize(
        VecCheckNan(VecEnv(16, max_episode_steps=TIME_LIMIT, seed=5), raise_exception=True),
        norm_obs=True,
        norm_reward=False,
    )
    raw.seed(5)
    norm.seed(5)
    raw.reset()
    norm.reset()
    ends = 0
    for _ in range(100):
        raw_obs, raw_rewards, raw_dones, raw_infos = raw.step(mixed_actions(16))
        obs, rewards, dones, infos = norm.step(mixed_actions(16))
        np.testing.assert_array_equal(norm.get_original_obs(), raw_obs)
        np.testing.assert_array_equal(rewards, raw_rewards)
        np.testing.assert_array_equal(dones, raw_dones)
        rms = norm.obs_rms
        assert isinstance(rms, RunningMeanStd)
        expected = np.clip((raw_obs - rms.mean) / np.sqrt(rms.var + norm.epsilon), -10, 10)
        np.testing.assert_allclose(obs, expected, rtol=1e-5, atol=1e-5)
        for i in np.flatnonzero(dones):
            terminal = raw_infos[i]["terminal_observation"]
            want = np.clip((terminal - rms.mean) / np.sqrt(rms.var + norm.epsilon), -10, 10)
            np.testing.assert_allclose(infos[i]["terminal_observation"], want, rtol=1e-5, atol=1e-5)
            ends += 1
    assert ends > 16


# -- errors ----------------------------------------------------------------------------


def test_bad_input_names_the_field() -> None:
    with pytest.raises(ValueError, match="autoreset"):
        VecEnv(2, autoreset="next-step")
    with pytest.raises(ValueError, match="bogus"):
        VecEnv(2, reward={"bogus": 1.0})
    venv = VecEnv(2)
    venv.reset()
    with pytest.raises(ValueError, match=r"`actions` must have shape \(2, 4\)"):
        venv.step(np.zeros((2, 3), dtype=np.float32))
    with pytest.raises(RuntimeError, match="step_async"):
        venv.step_wait()


# -- an algorithm ----------------------------------------------------------------------


def test_ppo_trains_saves_and_loads(tmp_path: Any) -> None:
    import torch
    from stable_baselines3 import PPO

    torch.set_num_threads(1)
    venv = VecEnv(16, max_episode_steps=20)
    model = PPO(
        "MlpPolicy",
        venv,
        n_steps=32,
        batch_size=128,
        n_epochs=1,
        policy_kwargs={"net_arch": [16]},
        seed=0,
        verbose=0,
    )
    model.learn(total_timesteps=1024)
    # 2 rollouts of 32 steps with 20-step time limits: every environment ended.
    assert model.num_timesteps == 1024
    episodes = model.ep_info_buffer
    assert episodes is not None and len(episodes) >= 16
    assert all(1 <= e["l"] <= 20 for e in episodes)
    path = tmp_path / "ppo.zip"
    model.save(path)
    loaded = PPO.load(path, env=venv)  # SB3 checks the spaces against the env
    obs = venv.reset()
    actions, _ = loaded.predict(obs, deterministic=True)
    assert actions.shape == (16, 4) and np.all(np.abs(actions) <= 1.0)
    np.testing.assert_array_equal(actions, model.predict(obs, deterministic=True)[0])
    with pytest.raises(ValueError, match="Observation spaces do not match"):
        PPO.load(path, env=VecEnv(16, observation={"attitude": "quaternion"}))


# -- the planar drone ------------------------------------------------------------------


def test_planar_adapter_is_the_planar_gymnasium_env_in_same_step_mode() -> None:
    """quadbatch.sb3.PlanarVecEnv: the planar env's spaces, its same-step episodes with
    the last observation as terminal_observation, TimeLimit.truncated for time-limit
    ends only, and VecNormalize on top."""
    from quadbatch.sb3 import DroneVecEnv, PlanarVecEnv

    n, limit = 8, 30
    venv = PlanarVecEnv(n, max_episode_steps=limit, seed=3)
    twin = quadbatch.PlanarVecEnv(n, autoreset="disabled", max_episode_steps=limit, seed=3)
    assert isinstance(venv, DroneVecEnv) and isinstance(venv, Sb3VecEnv)
    assert not isinstance(venv, VecEnv)
    check_for_correct_spaces(venv, twin.single_observation_space, twin.single_action_space)
    assert venv.observation_space.shape == (9,)
    assert venv.action_space == gym.spaces.Box(-1.0, 1.0, (2,), np.float32)
    obs = venv.reset()
    twin_obs, _ = twin.reset()
    np.testing.assert_array_equal(obs, twin_obs)
    p = twin.nominal_params
    actions = np.zeros((n, 2), dtype=np.float32)
    actions[0::2, 0] = -1.0  # rotors off: a crash
    actions[1::2, 0] = 9.80665 * p["mass"] / p["thrust_max"] - 1.0  # hover to the limit
    seen = {"crashed": 0, "time-limit": 0}
    for _ in range(2 * limit):
        obs, rewards, dones, infos = venv.step(actions)
        twin_obs, twin_rewards, term, trunc, twin_infos = twin.step(actions)
        np.testing.assert_array_equal(rewards, twin_rewards)
        np.testing.assert_array_equal(dones, term | trunc)
        for i in np.flatnonzero(dones):
            reason = _quadbatch.REASON_NAMES[twin_infos["reason"][i]]
            seen[reason] += 1
            np.testing.assert_array_equal(infos[i]["terminal_observation"], twin_obs[i])
            assert infos[i]["TimeLimit.truncated"] is (reason == "time-limit")
        if dones.any():
            twin_obs, _ = twin.reset(options={"reset_mask": dones})
        np.testing.assert_array_equal(obs, twin_obs)
    assert seen["crashed"] >= n // 2 and seen["time-limit"] >= n // 2, seen
    norm = VecNormalize(PlanarVecEnv(n, max_episode_steps=limit))
    assert norm.reset().shape == (n, 9)
    norm.step(actions)
    with pytest.raises(ValueError, match="autoreset"):
        PlanarVecEnv(2, autoreset="next-step")
