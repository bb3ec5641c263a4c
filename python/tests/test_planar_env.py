"""quadbatch.PlanarVecEnv through gymnasium's API: spaces, shapes and dtypes, agreement
with the Rust environment, the autoreset modes against gymnasium's own wrappers and
against each other, PD policies written here hovering the drone, TOML and make_vec."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pytest

import quadbatch
from quadbatch import _quadbatch

pytestmark = pytest.mark.skipif(
    not quadbatch.has_rust_env(), reason="this build of quadbatch has no Rust environment"
)

G = 9.80665
NAMES = ["ex", "ey", "vx", "vy", "sin_theta", "cos_theta", "omega", "a0", "a1"]
TIME_LIMIT_CODE = list(_quadbatch.REASON_NAMES).index("time-limit")
CRASHED_CODE = list(_quadbatch.REASON_NAMES).index("crashed")


def random_actions(rng: np.random.Generator, n: int, scale: float = 1.0) -> np.ndarray:
    return (rng.uniform(-1.0, 1.0, size=(n, 2)) * scale).astype(np.float32)


def hover_action(env: quadbatch.PlanarVecEnv) -> float:
    """The CTBR collective that holds hover: `g m / T_max - 1`."""
    p = env.nominal_params
    return G * p["mass"] / p["thrust_max"] - 1.0


def mixed_actions(env: quadbatch.PlanarVecEnv) -> np.ndarray:
    """Even environments cut the thrust (they fall and crash within about 25 steps); odd
    ones hold the hover collective with zero pitch rate (they run to the time limit)."""
    actions = np.zeros((env.num_envs, 2), dtype=np.float32)
    actions[0::2, 0] = -1.0
    actions[1::2, 0] = hover_action(env)
    return actions


# -- spaces, dtypes, shapes -----------------------------------------------------------


@pytest.mark.parametrize("num_envs", [1, 2048])
def test_spaces_shapes_and_dtypes(num_envs: int) -> None:
    env = quadbatch.PlanarVecEnv(num_envs, max_episode_steps=20)
    assert isinstance(env, gym.vector.VectorEnv)
    assert env.observation_names == NAMES
    assert (env.obs_dim, env.action_dim) == (9, 2)
    obs_space, act_space = env.single_observation_space, env.single_action_space
    assert obs_space.shape == (9,) and obs_space.dtype == np.float32
    assert act_space.shape == (2,) and act_space.dtype == np.float32
    np.testing.assert_array_equal(act_space.low, [-1.0, -1.0])
    np.testing.assert_array_equal(act_space.high, [1.0, 1.0])
    # The Rust bounds: +-1 for sin, cos and the previous action, unbounded elsewhere.
    inf = np.inf
    np.testing.assert_array_equal(obs_space.low, [-inf] * 4 + [-1, -1, -inf, -1, -1])
    np.testing.assert_array_equal(obs_space.high, [inf] * 4 + [1, 1, inf, 1, 1])
    assert env.observation_space.shape == (num_envs, 9)
    assert env.action_space.shape == (num_envs, 2)
    obs, info = env.reset(seed=3)
    assert info == {}
    assert obs.shape == (num_envs, 9) and obs.dtype == np.float32
    assert obs.flags["C_CONTIGUOUS"]
    assert env.observation_space.contains(obs)
    np.testing.assert_allclose(obs[:, 4] ** 2 + obs[:, 5] ** 2, 1.0, rtol=1e-5)
    np.testing.assert_array_equal(obs[:, 7:], 0.0)  # no previous action after a reset
    env.action_space.seed(0)
    for _ in range(25):
        actions = env.action_space.sample()
        obs, rewards, term, trunc, infos = env.step(actions)
        assert obs.shape == (num_envs, 9) and obs.dtype == np.float32
        assert rewards.shape == (num_envs,) and rewards.dtype == np.float32
        assert term.shape == trunc.shape == (num_envs,)
        assert term.dtype == trunc.dtype == np.bool_
        assert env.observation_space.contains(obs), "an observation left the observation space"
        assert np.all(np.isfinite(rewards))
    assert isinstance(infos, dict)


def test_rotor_speeds_from_toml_widen_the_space(tmp_path: Path) -> None:
    text = 'action = "rotor-thrusts"\nseed = 4\n[observation]\nrotor_speeds = true\n'
    env = quadbatch.PlanarVecEnv.from_toml(text, num_envs=4)
    assert isinstance(env, quadbatch.PlanarVecEnv)
    assert env.observation_names == [*NAMES, "n0", "n1"]
    assert env.config["action"] == "rotor-thrusts" and env.config["seed"] == 4
    space = env.single_observation_space
    np.testing.assert_array_equal(space.low[-2:], [0.0, 0.0])
    np.testing.assert_array_equal(space.high[-2:], [1.0, 1.0])
    obs, _ = env.reset()
    full = np.ones((4, 2), dtype=np.float32)
    for _ in range(10):
        obs, *_ = env.step(full)
    np.testing.assert_allclose(obs[:, -2:], 1.0, atol=1e-3)  # full thrust: n = n_max
    # The same config from a file, and from keywords, gives the same episodes.
    path = tmp_path / "planar.toml"
    path.write_text(text)
    from_file = quadbatch.PlanarVecEnv.from_toml(path, num_envs=4)
    from_kwargs = quadbatch.PlanarVecEnv(
        4, action="rotor-thrusts", seed=4, observation={"rotor_speeds": True}
    )
    first, _ = env.reset(seed=4)
    np.testing.assert_array_equal(from_file.reset()[0], first)
    np.testing.assert_array_equal(from_kwargs.reset()[0], first)


@pytest.mark.parametrize("autoreset", ["next-step", "same-step", "disabled"])
def test_python_env_matches_rust_env(autoreset: str) -> None:
    n = 32
    config = {"max_episode_steps": 15, "autoreset": autoreset, "seed": 9}
    rust = _quadbatch.RustPlanarVecEnv(n, config)
    env = quadbatch.PlanarVecEnv(n, **config)
    np.testing.assert_array_equal(rust.reset(9, None), env.reset()[0])
    rng = np.random.default_rng(0)
    for _ in range(40):
        actions = random_actions(rng, n, 0.5)
        r = rust.step(actions)
        obs, rewards, term, trunc, _ = env.step(actions)
        for a, b in zip(r[:4], (obs, rewards, term, trunc)):
            np.testing.assert_array_equal(a, b)


# -- autoreset ------------------------------------------------------------------------


MODES = ["next-step", "same-step", "disabled"]


def step_modes(n: int = 8, limit: int = 40, steps: int = 60) -> dict[str, list[tuple[Any, ...]]]:
    """The same seed and actions in the three autoreset modes, every step's result."""
    envs = {
        mode: quadbatch.PlanarVecEnv(n, autoreset=mode, max_episode_steps=limit, seed=21)
        for mode in MODES
    }
    firsts = [env.reset()[0] for env in envs.values()]
    for other in firsts[1:]:
        np.testing.assert_array_equal(firsts[0], other)
    actions = mixed_actions(envs["next-step"])
    return {mode: [env.step(actions) for _ in range(steps)] for mode, env in envs.items()}


def test_autoreset_modes_follow_gymnasium_timelines() -> None:
    """Each environment's first episode end, step t, in the three modes (docs/env.md):
    next-step returns the last obs at t and the new episode's first obs at t + 1 with
    reward 0 and no flag; same-step returns the new first obs at t with the last one in
    `final_obs`; disabled repeats the last obs, reward 0 and the flag after t."""
    runs = step_modes()
    nxt, same, off = runs["next-step"], runs["same-step"], runs["disabled"]
    rows = {mode: np.stack([r[0] for r in run]) for mode, run in runs.items()}
    rewards = {mode: np.stack([r[1] for r in run]) for mode, run in runs.items()}
    done = {mode: np.stack([r[2] | r[3] for r in run]) for mode, run in runs.items()}
    for i in range(8):
        t = int(np.argmax(done["next-step"][:, i]))
        assert done["next-step"][t, i], f"env {i}'s episode never ended"
        for mode in MODES:
            assert not done[mode][:t, i].any() and done[mode][t, i]
            np.testing.assert_array_equal(
                rewards[mode][: t + 1, i], rewards["next-step"][: t + 1, i]
            )
        # Until the end the three are one episode.
        np.testing.assert_array_equal(rows["disabled"][: t + 1, i], rows["next-step"][: t + 1, i])
        np.testing.assert_array_equal(rows["same-step"][:t, i], rows["next-step"][:t, i])
        last = rows["next-step"][t, i]
        code = nxt[t][4]["reason"][i]
        assert code == (CRASHED_CODE if i % 2 == 0 else TIME_LIMIT_CODE), (i, code)
        # Episode statistics at the end, the same in every mode.
        for run in (nxt, same, off):
            info = run[t][4]
            assert info["_episode"][i]
            assert info["episode"]["l"][i] == t + 1
            np.testing.assert_allclose(
                info["episode"]["r"][i], rewards["next-step"][: t + 1, i].sum(), rtol=1e-5
            )
        # same-step: the last obs in final_obs, the new episode's first obs returned.
        info = same[t][4]
        assert info["_final_obs"][i]
        np.testing.assert_array_equal(info["final_obs"][i], last)
        first = rows["same-step"][t, i]
        assert not np.array_equal(first, last)
        np.testing.assert_array_equal(first[7:], [0.0, 0.0])  # no previous action yet
        # next-step: the step after the end returns that same first obs, reward 0, no flag.
        assert "final_obs" not in nxt[t][4]
        np.testing.assert_array_equal(rows["next-step"][t + 1, i], first)
        assert rewards["next-step"][t + 1, i] == 0.0
        assert not done["next-step"][t + 1, i]
        # disabled: the last obs again, reward 0, the same flag, reported once.
        np.testing.assert_array_equal(
            rows["disabled"][t + 1 :, i], np.broadcast_to(last, (60 - t - 1, 9))
        )
        assert not rewards["disabled"][t + 1 :, i].any()
        assert done["disabled"][t + 1 :, i].all()
        assert not any(r[4].get("_episode", np.zeros(8, bool))[i] for r in off[t + 1 :])


@pytest.mark.parametrize("mode", ["next-step", "same-step"])
def test_episode_statistics_match_gymnasiums_wrapper(mode: str) -> None:
    """gymnasium's RecordEpisodeStatistics counts returns and lengths from the rewards
    and flags alone, by the autoreset mode in the metadata: it agrees with the
    statistics the Rust side reports over several episodes per environment."""
    env = quadbatch.PlanarVecEnv(16, autoreset=mode, max_episode_steps=30, seed=5)
    wrapped = gym.wrappers.vector.RecordEpisodeStatistics(env, stats_key="gym")
    wrapped.reset()
    rng = np.random.default_rng(5)
    base = mixed_actions(env)
    ended = 0
    for _ in range(150):
        actions = np.clip(base + random_actions(rng, 16, 0.1), -1, 1).astype(np.float32)
        _, _, term, trunc, infos = wrapped.step(actions)
        done = term | trunc
        if not done.any():
            assert "episode" not in infos and "gym" not in infos
            continue
        ended += int(done.sum())
        np.testing.assert_array_equal(infos["_episode"], done)
        np.testing.assert_array_equal(infos["_gym"], done)
        np.testing.assert_array_equal(infos["episode"]["l"][done], infos["gym"]["l"][done])
        np.testing.assert_allclose(
            infos["episode"]["r"][done], infos["gym"]["r"][done], rtol=1e-5, atol=1e-5
        )
    assert ended >= 40, f"only {ended} episodes ended"


def test_gymnasium_vector_wrappers_run_on_it() -> None:
    """ClipAction, NormalizeObservation (which takes next-step or disabled autoreset
    only) and DictInfoToList over the env: the per-environment infos carry the episode
    statistics and the reason, and the step after the end starts the next episode."""
    env = quadbatch.PlanarVecEnv(4, max_episode_steps=5)
    wrapped = gym.wrappers.vector.DictInfoToList(
        gym.wrappers.vector.NormalizeObservation(gym.wrappers.vector.ClipAction(env))
    )
    obs, infos = wrapped.reset(seed=0)
    assert obs.shape == (4, 9) and infos == [{}, {}, {}, {}]
    for _ in range(4):
        obs, _, _, trunc, infos = wrapped.step(np.full((4, 2), 3.0, dtype=np.float32))
        assert not trunc.any() and infos == [{}, {}, {}, {}]
    obs, _, _, trunc, infos = wrapped.step(np.zeros((4, 2), dtype=np.float32))
    assert trunc.all() and len(infos) == 4
    for info in infos:
        assert info["episode"]["l"] == 5
        assert list(_quadbatch.REASON_NAMES)[info["reason"]] == "time-limit"
    obs, rewards, _, trunc, infos = wrapped.step(np.zeros((4, 2), dtype=np.float32))
    assert not trunc.any() and not rewards.any() and np.all(np.isfinite(obs))


def test_reset_mask_resets_only_marked_envs() -> None:
    env = quadbatch.PlanarVecEnv(5, seed=1)
    env.reset()
    rng = np.random.default_rng(1)
    for _ in range(5):
        obs, *_ = env.step(random_actions(rng, 5, 0.2))
    mask = np.array([False, True, False, False, True])
    after, _ = env.reset(options={"reset_mask": mask})
    np.testing.assert_array_equal(after[~mask], obs[~mask])
    assert not np.array_equal(after[mask], obs[mask])
    started = [env.rust_env.episodes_started(i) for i in range(5)]
    assert started == [1, 2, 1, 1, 2]
    with pytest.raises(ValueError, match=r"reset_mask.*\(5,\)"):
        env.reset(options={"reset_mask": np.ones(4, dtype=bool)})


# -- PD policies hover the drone -------------------------------------------------------


def pd(obs: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A PD position loop (gains 4 and 3) giving the desired acceleration `f`, the pitch
    `theta` and the attitude error `theta - theta_d`, `theta_d = atan2(-f_x, f_y)`."""
    e, v = obs[:, 0:2], obs[:, 2:4]
    f = np.stack([-4.0 * e[:, 0] - 3.0 * v[:, 0], G - 4.0 * e[:, 1] - 3.0 * v[:, 1]], axis=1)
    theta = np.arctan2(obs[:, 4], obs[:, 5])
    theta_d = np.arctan2(-f[:, 0], f[:, 1])
    return f, theta, theta - theta_d


def position_error(obs: np.ndarray) -> np.ndarray:
    return np.hypot(obs[:, 0], obs[:, 1])


def test_pd_policy_through_ctbr_hovers_every_drone() -> None:
    """Collective thrust `c = -f_x sin(theta) + f_y cos(theta)` and pitch rate
    `-8 (theta - theta_d)`: every drone within 2 cm of its target after 3 s (150 steps
    at 50 Hz), none terminated."""
    env = quadbatch.PlanarVecEnv(256, action="ctbr", max_episode_steps=10_000)
    p, rate = env.nominal_params, env.config["limits"]["rate"]
    c_max = 2.0 * p["thrust_max"] / p["mass"]
    obs, _ = env.reset(seed=1)
    start = position_error(obs).max()
    for _ in range(150):
        f, theta, e_theta = pd(obs)
        c = -f[:, 0] * np.sin(theta) + f[:, 1] * np.cos(theta)
        actions = np.stack([2.0 * c / c_max - 1.0, -8.0 * e_theta / rate], axis=1)
        obs, _, term, trunc, _ = env.step(actions.astype(np.float32))
        assert not term.any() and not trunc.any(), "a drone's episode ended"
    worst = position_error(obs).max()
    assert start > 0.1, f"the drones started on their targets ({start} m)"
    assert worst < 0.02, f"worst position error after 3 s: {worst} m (from {start} m)"


def test_pd_policy_through_rotor_thrusts_hovers_every_drone() -> None:
    """Thrust `m (-f_x sin(theta) + f_y cos(theta))` and torque `J (-150 e_theta - 20
    omega)` split onto rotor 1 at -arm and rotor 2 at +arm: every drone within 2 cm of
    its target after 3 s (750 steps at 250 Hz)."""
    env = quadbatch.PlanarVecEnv(
        64, action="rotor-thrusts", decimation=2, max_episode_steps=100_000
    )
    p = env.nominal_params
    obs, _ = env.reset(seed=2)
    start = position_error(obs).max()
    for _ in range(750):
        f, theta, e_theta = pd(obs)
        thrust = p["mass"] * (-f[:, 0] * np.sin(theta) + f[:, 1] * np.cos(theta))
        torque = p["inertia"] * (-150.0 * e_theta - 20.0 * obs[:, 6])
        rotors = np.stack(
            [thrust / 2 - torque / (2 * p["arm"]), thrust / 2 + torque / (2 * p["arm"])], axis=1
        )
        actions = 2.0 * (rotors - p["thrust_min"]) / (p["thrust_max"] - p["thrust_min"]) - 1.0
        obs, _, term, _, _ = env.step(actions.astype(np.float32))
        assert not term.any(), "a drone terminated"
    worst = position_error(obs).max()
    assert start > 0.1, f"the drones started on their targets ({start} m)"
    assert worst < 0.02, f"worst position error after 3 s: {worst} m (from {start} m)"


def test_zero_thrust_crashes_along_y() -> None:
    """y is up: with the rotors off every drone falls and crashes on the ground."""
    env = quadbatch.PlanarVecEnv(8, action="rotor-thrusts", autoreset="disabled")
    env.reset(seed=0)
    off = -np.ones((8, 2), dtype=np.float32)
    for _ in range(40):
        obs, _, term, _, infos = env.step(off)
        if "episode" in infos:
            assert (infos["reason"][infos["_episode"]] == CRASHED_CODE).all()
    assert term.all()
    assert (obs[:, 3] < -2.0).all(), "the drones did not fall along -y"


# -- make_vec --------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("env_id", "task"),
    [
        ("quadbatch/PlanarHover-v0", "hover"),
        ("quadbatch/PlanarWaypoint-v0", "waypoint"),
        ("quadbatch/PlanarTrack-v0", "track"),
    ],
)
def test_make_vec(env_id: str, task: str) -> None:
    env = gym.make_vec(env_id, num_envs=16, max_episode_steps=50, autoreset="same-step")
    assert env.num_envs == 16
    assert isinstance(env.unwrapped, quadbatch.PlanarVecEnv)
    assert env.unwrapped.config["task"] == task
    assert env.unwrapped.config["max_episode_steps"] == 50
    assert env.metadata["autoreset_mode"] == gym.vector.AutoresetMode.SAME_STEP
    obs, _ = env.reset(seed=0)
    assert obs.shape == (16, 9)
    env.step(np.zeros((16, 2), dtype=np.float32))
    env.close()


def test_planar_track_follows_its_trajectory() -> None:
    """The track task's target moves along the figure-8 in the plane (z stays 0), and
    the position mode with zero actions follows it without an episode ending."""
    env = quadbatch.PlanarVecEnv(2, task="track", action="position", seed=0)
    env.reset()
    targets = []
    for _ in range(100):
        _, _, term, trunc, _ = env.step(np.zeros((2, 2), dtype=np.float32))
        assert not term.any() and not trunc.any()
        targets.append(env.rust_env.target(0))
    xyz = np.array(targets)
    assert np.ptp(xyz[:, 0]) > 0.3 and np.ptp(xyz[:, 1]) > 0.05, np.ptp(xyz, axis=0)
    assert np.all(xyz[:, 2] == 0.0)


# -- bad input ---------------------------------------------------------------------------


def test_bad_actions_raise_value_error_with_expected_shape() -> None:
    env = quadbatch.PlanarVecEnv(4)
    env.reset(seed=0)
    good = np.zeros((4, 2), dtype=np.float32)
    bad: list[Any] = [
        good.astype(np.float64),
        good.astype(">f4"),
        np.zeros((4, 4), dtype=np.float32),  # the quadrotor's action shape
        np.zeros((4, 2, 1), dtype=np.float32),
        np.zeros(8, dtype=np.float32),
        np.zeros((4, 4), dtype=np.float32)[:, ::2],
        good.tolist(),
        None,
    ]
    for actions in bad:
        with pytest.raises(ValueError, match=r"`actions` must be .*\(4, 2\).*float32"):
            env.step(actions)
    env.step(good)


def test_nan_action_terminates_only_that_env() -> None:
    env = quadbatch.PlanarVecEnv(6)
    env.reset(seed=0)
    actions = np.zeros((6, 2), dtype=np.float32)
    actions[2, 1] = np.nan
    actions[4, 0] = np.inf
    obs, rewards, term, trunc, infos = env.step(actions)
    np.testing.assert_array_equal(term, [False, False, True, False, True, False])
    assert not trunc.any()
    names = [_quadbatch.REASON_NAMES[c] for c in infos["reason"][term]]
    assert names == ["invalid-action", "invalid-action"]
    assert np.all(np.isfinite(obs)) and np.all(np.isfinite(rewards))
    _, _, term, _, _ = env.step(np.zeros((6, 2), dtype=np.float32))
    assert not term[[0, 1, 3, 5]].any()


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"task": "fly"}, "task"),
        ({"action": "joystick"}, "action"),
        ({"action": "velocity", "limits": {"velocity": [1.0, 1.0, 1.0]}}, "limits.velocity"),
        ({"autoreset": "sometimes"}, "autoreset"),
        ({"decimation": 0}, "decimation"),
        ({"max_episode_steps": "long"}, "max_episode_steps.*expected u32"),
        ({"seed": 1.5}, "seed"),
        ({"reward": {"bogus": 1.0}}, "bogus"),
        ({"no_such_key": 1}, "no_such_key"),
        ({"dt": -0.01}, "dt"),
        ({"reset": {"target": [0.0, 1.0, 2.0]}}, r"reset.target"),
        ({"reset": {"attitude": [0.1, 0.1]}}, "reset.attitude"),
        ({"limits": {"rate": 0.0}}, "limits.rate"),
        ({"termination": {"bounds": [1.0, 0.0]}}, r"termination.bounds\[1\]"),
        ({"randomize": {"torque_ratio": 0.1}}, "randomize.torque_ratio"),
        ({"observation": {"attitude": "matrix"}}, "attitude"),
        ({"preset": "hummingbird"}, "preset"),
    ],
)
def test_bad_config_raises_value_error_naming_the_field(
    kwargs: dict[str, Any], message: str
) -> None:
    with pytest.raises(ValueError, match=message):
        quadbatch.PlanarVecEnv(2, **kwargs)


def test_bad_toml_and_num_envs() -> None:
    with pytest.raises(ValueError, match="limits.rate"):
        quadbatch.PlanarVecEnv.from_toml("[limits]\nrate = -1.0\n")
    with pytest.raises(ValueError, match="bogus"):
        quadbatch.PlanarVecEnv.from_toml("bogus = 1\n")
    with pytest.raises(ValueError, match="TOML"):
        quadbatch.PlanarVecEnv.from_toml(b"seed = 1")  # type: ignore[arg-type]
    for n in [0, -3, 2.5, "4", None, True]:
        with pytest.raises(ValueError, match="num_envs"):
            quadbatch.PlanarVecEnv(n)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="render_mode"):
        quadbatch.PlanarVecEnv(2, render_mode="human")
