"""quadbatch.Sim: construction, stepping, arrays, errors."""

from __future__ import annotations

import numpy as np
import pytest

import quadbatch
from quadbatch import Sim


def test_hover_converges() -> None:
    sim = Sim(64, initial_position=[0.0, 0.0, 0.0], setpoint=[0.0, 0.0, 1.0])
    sim.step(2500)  # 5 s at 2 ms
    z = sim.state()["pos"][2]
    assert z.shape == (64,)
    assert np.all(np.abs(z - 1.0) < 0.02)
    assert np.all(sim.status() == 0)
    assert sim.steps_taken == 2500
    assert sim.time == pytest.approx(5.0)


def test_arrays_shapes_and_dtypes() -> None:
    n = 10
    sim = Sim(n, dt=0.001, integrator="euler")
    state = sim.state()
    expected = {
        "pos": 3,
        "vel": 3,
        "quat": 4,
        "omega": 3,
        "rotor_speed": 4,
        "rotor_cmd": 4,
        "pos_int": 3,
        "gust": 3,
    }
    assert {k: v.shape for k, v in state.items()} == {k: (d, n) for k, d in expected.items()}
    assert all(v.dtype == np.float32 for v in state.values())
    stacked = sim.state_array()
    assert stacked.shape == (n, len(quadbatch.STATE_COLUMNS)) == (n, 27)
    assert stacked.dtype == np.float32
    assert stacked.flags["C_CONTIGUOUS"]
    np.testing.assert_array_equal(
        stacked[:, quadbatch.STATE_COLUMNS.index("pos[2]")], state["pos"][2]
    )
    metrics = sim.metrics()
    assert set(quadbatch.METRIC_COLUMNS) | {"rms_error"} == set(metrics)
    assert all(v.shape == (n,) and v.dtype == np.float32 for v in metrics.values())
    assert sim.metrics_array().shape == (n, 6)
    status = sim.status()
    assert status.shape == (n,) and status.dtype == np.uint32
    assert len(sim) == sim.drones == n
    assert sim.dt == pytest.approx(0.001)
    assert sim.backend == "cpu"


def test_stacked_arrays_hold_every_component_in_column_order() -> None:
    n = 6
    sim = Sim(n, initial_position=[0.3, -0.2, 0.1], setpoint=[0.0, 0.0, 1.0])
    sim.step(50)
    state = sim.state()
    stacked = sim.state_array()
    for k, column in enumerate(quadbatch.STATE_COLUMNS):
        name, index = column.rstrip("]").split("[")
        np.testing.assert_array_equal(stacked[:, k], state[name][int(index)], err_msg=column)
    metrics = sim.metrics()
    stacked = sim.metrics_array()
    assert stacked.shape == (n, len(quadbatch.METRIC_COLUMNS))
    for k, column in enumerate(quadbatch.METRIC_COLUMNS):
        np.testing.assert_array_equal(stacked[:, k], metrics[column], err_msg=column)
    # The flight has accumulated time and error: not a batch of zeros.
    assert np.all(metrics["active_time"] > 0) and np.all(metrics["err_sq_int"] > 0)


def test_state_is_a_copy() -> None:
    sim = Sim(4, initial_position=[0.0, 0.0, 0.5])
    before = sim.state()["pos"][2].copy()
    z = sim.state()["pos"][2]
    sim.step(100)
    np.testing.assert_array_equal(z, before)


def test_per_drone_setpoints_and_initial() -> None:
    n = 8
    targets = np.stack([np.arange(n) * 0.1, np.zeros(n), np.ones(n)], axis=1)
    sim = Sim(n, initial_position=targets, setpoint=targets)
    sim.step(10)
    np.testing.assert_allclose(sim.state()["pos"][0], targets[:, 0], atol=1e-3)
    new = targets + [0.0, 0.0, 0.5]
    sim.set_setpoints(new, yaw=np.zeros(n))
    sim.step(2500)
    np.testing.assert_allclose(sim.state()["pos"][2], new[:, 2], atol=0.02)
    assert sim.target_position(3) == pytest.approx(list(new[3]))


def test_direct_rotor_thrusts() -> None:
    sim = Sim(4, controller="direct")
    sim.set_rotor_thrusts(np.zeros((4, 4), dtype=np.float32))
    sim.step(200)
    assert np.all(sim.state()["vel"][2] < -0.5)  # falling with the rotors off


def test_rotor_thrusts_wrong_shape_and_dtype() -> None:
    sim = Sim(4, controller="direct")
    with pytest.raises(ValueError, match=r"\(4, 4\).*float32"):
        sim.set_rotor_thrusts(np.zeros((4, 4)))
    with pytest.raises(ValueError, match=r"\(4, 4\)"):
        sim.set_rotor_thrusts(np.zeros((4, 3), dtype=np.float32))
    with pytest.raises(ValueError, match="non-finite|finite"):
        sim.set_rotor_thrusts(np.full((4, 4), np.nan, dtype=np.float32))


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"dt": -1.0}, "dt"),
        ({"dt": "fast"}, "dt"),
        ({"integrator": "leapfrog"}, "integrator"),
        ({"controller": "pid"}, "controller"),
        ({"not_a_field": 1}, "not_a_field"),
        ({"disturbance": {"gust_std": [-1.0, 0.0, 0.0]}}, "gust_std"),
        ({"backend": "tpu"}, "backend"),
        ({"preset": "tello"}, "tello"),
        ({"setpoint": [0.0, 1.0]}, "setpoint"),
        ({"initial_position": np.zeros((3, 2))}, "initial_position"),
        ({"setpoint": [np.nan, 0.0, 1.0]}, "setpoints"),
    ],
)
def test_bad_kwargs_raise_value_error_naming_the_field(kwargs: dict, field: str) -> None:
    with pytest.raises(ValueError, match=field):
        Sim(4, **kwargs)


def test_bad_drone_count() -> None:
    with pytest.raises(ValueError, match="drones"):
        Sim(0)
    with pytest.raises(ValueError, match="drones"):
        Sim(-3)


def test_out_of_memory_is_value_error() -> None:
    with pytest.raises(ValueError, match="memory|needs"):
        Sim(10**13)


SCENARIO = """
drones = 16
seed = 3
[sim]
dt = 0.002
integrator = "rk4"
duration = 2.0
[initial]
position = [0.0, 0.0, 0.0]
[setpoint]
position = [0.0, 0.0, 1.0]
"""


def test_from_toml() -> None:
    sim = Sim.from_toml(SCENARIO)
    assert sim.drones == 16
    sim.step(1500)
    assert np.all(np.abs(sim.state()["pos"][2] - 1.0) < 0.05)


def test_from_toml_errors_name_the_key() -> None:
    with pytest.raises(ValueError, match="bogus"):
        Sim.from_toml(SCENARIO + "\nbogus = 1\n")
    with pytest.raises(ValueError, match="dt"):
        Sim.from_toml(SCENARIO.replace("dt = 0.002", "dt = -0.002"))
    with pytest.raises(ValueError, match="quadrotor"):
        Sim.from_toml('[vehicle]\nkind = "planar"\n')


def test_auto_backend_hovers() -> None:
    """`backend="auto"`: the GPU where an adapter exists (lavapipe in CI), else the CPU."""
    sim = Sim(64, backend="auto", initial_position=[0.0, 0.0, 0.0])
    assert sim.backend in ("cpu", "gpu") and sim.backend_note
    sim.step(2500)
    assert np.all(np.abs(sim.state()["pos"][2] - 1.0) < 0.02)


def test_repr() -> None:
    assert "Sim(drones=2" in repr(Sim(2))
