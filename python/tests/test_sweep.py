"""quadbatch.sweep: a small sweep and its shards from Python."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

import quadbatch

SPEC = """
seed = 5
[sim]
duration = 0.5
[sweep]
repetitions = 2
[sweep.gains.kp_pos_z]
values = [4.0, 8.0, 12.0, 16.0]
"""


def test_sweep_returns_the_summary(tmp_path: Path) -> None:
    summary = quadbatch.sweep(SPEC, tmp_path / "out")
    assert summary["run"]["gain_sets_done"] == 4
    assert summary["swept_gains"] == ["kp_pos_z"]
    assert summary["seed"] == 5
    on_disk = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert on_disk == summary
    assert (tmp_path / "out" / "gain_sets.csv").exists()


def test_sweep_shards_and_spec_file(tmp_path: Path) -> None:
    spec = tmp_path / "spec.toml"
    spec.write_text(SPEC)
    a = quadbatch.sweep(spec, tmp_path / "a", shard=(0, 2))
    b = quadbatch.sweep(str(spec), tmp_path / "b", shard=(1, 2))
    assert a["run"]["gain_set_range"] == [0, 2]
    assert b["run"]["gain_set_range"] == [2, 4]
    assert a["run"]["gain_sets_done"] + b["run"]["gain_sets_done"] == 4


def test_sweep_errors(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="shard"):
        quadbatch.sweep(SPEC, tmp_path / "x", shard=(2, 2))
    with pytest.raises(ValueError, match="nonsense"):
        quadbatch.sweep(SPEC + "\nnonsense = 1\n", tmp_path / "y")
    with pytest.raises(OSError):
        quadbatch.sweep(tmp_path / "missing.toml", tmp_path / "z")
    quadbatch.sweep(SPEC, tmp_path / "w")
    with pytest.raises(ValueError):
        # Another sweep's folder is refused unless force=True.
        quadbatch.sweep(SPEC.replace("seed = 5", "seed = 6"), tmp_path / "w")
    assert (
        quadbatch.sweep(SPEC.replace("seed = 5", "seed = 6"), tmp_path / "w", force=True)["seed"]
        == 6
    )
