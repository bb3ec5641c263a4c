"""quadbatch.sb3.VecEnv against Stable-Baselines3's VecEnv interface (skipped without SB3)."""

from __future__ import annotations

import numpy as np
import pytest

import quadbatch

pytestmark = pytest.mark.skipif(
    not quadbatch.has_rust_env(), reason="no Rust environment in this build"
)

sb3 = pytest.importorskip("stable_baselines3", reason="stable-baselines3 is not installed")

from quadbatch.sb3 import VecEnv  # noqa: E402


def test_interface_and_terminal_observation() -> None:
    from stable_baselines3.common.vec_env.base_vec_env import VecEnv as Sb3VecEnv

    venv = VecEnv(8, max_episode_steps=5)
    assert isinstance(venv, Sb3VecEnv)
    assert venv.num_envs == 8
    assert venv.observation_space.shape == (venv.env.obs_dim,)
    assert venv.action_space.shape == (venv.env.action_dim,)
    venv.seed(3)
    obs = venv.reset()
    assert obs.shape == (8, venv.env.obs_dim) and obs.dtype == np.float32
    actions = np.zeros((8, venv.env.action_dim), dtype=np.float32)
    for _ in range(4):
        obs, rewards, dones, infos = venv.step(actions)
        assert not dones.any() and all(info == {} for info in infos)
    obs, rewards, dones, infos = venv.step(actions)
    assert dones.all()
    for i, info in enumerate(infos):
        assert info["TimeLimit.truncated"] is True
        assert info["terminal_observation"].shape == (venv.env.obs_dim,)
        assert not np.array_equal(info["terminal_observation"], obs[i])
        assert info["episode"]["l"] == 5
    assert venv.get_attr("num_envs") == [8] * 8
    assert venv.env_is_wrapped(object) == [False] * 8


def test_seed_reproduces() -> None:
    a, b = VecEnv(4), VecEnv(4)
    a.seed(11)
    b.seed(11)
    np.testing.assert_array_equal(a.reset(), b.reset())


def test_ppo_runs_a_few_updates() -> None:
    from stable_baselines3 import PPO

    venv = VecEnv(16, max_episode_steps=20)
    model = PPO("MlpPolicy", venv, n_steps=8, batch_size=64, n_epochs=1, verbose=0)
    model.learn(total_timesteps=256)
    assert len(model.ep_info_buffer) > 0
