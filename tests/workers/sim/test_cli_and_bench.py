"""The simulation's CLI commands and its benchmark."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
from typer.testing import CliRunner

from metaskill.cli import app
from workers.sim.bench import run_sim_benchmark

pytestmark = pytest.mark.sim

REPO = Path(__file__).resolve().parents[3]


def test_oracle_json() -> None:
    res = CliRunner().invoke(app, ["oracle", "--scenario", "a", "--json"])
    assert res.exit_code == 0, res.output
    data = json.loads(res.output)
    assert data["success"] is True and data["steps"] == 4
    assert data["sim_time_s"] > 0 and data["wall_s"] > 0
    # the work clock's seconds: what exploration's budgets count, the same on any machine
    assert data["work_s"] > 0


def test_run_oracle_with_snapshot(tmp_path: Path) -> None:
    from workers.sim.oracle import run_oracle

    result = run_oracle("c1", tmp_path / "goal.png")
    assert result["success"] and result["steps"] == 8
    assert (tmp_path / "goal.png").read_bytes()[:4] == b"\x89PNG"


def test_unknown_scenario_is_a_clean_error() -> None:
    res = CliRunner().invoke(app, ["oracle", "--scenario", "zz"])
    assert res.exit_code == 2


def test_execute_plan_files(tmp_path: Path) -> None:
    good = tmp_path / "good.json"
    good.write_text(
        json.dumps(
            {
                "positions": {"q": [0.0, 1.42, 0.70]},
                "steps": [
                    ["nav-in-reach", "origin", "cube1", "grasp0", "robot1"],
                    ["grasp", "cube1", "grasp0", "robot1"],
                    ["nav-in-reach", "cube1", "q", "grasp0", "robot1"],
                    {"step": ["place", "cube1", "q", "grasp0", "robot1"]},
                ],
            }
        )
    )
    res = CliRunner().invoke(app, ["execute", "--scenario", "a", "--plan", str(good), "--json"])
    assert res.exit_code == 0, res.output
    assert json.loads(res.output)["goal_reached"] is True
    bad = tmp_path / "bad.pddl"
    bad.write_text("(grasp cube1 grasp0 robot1)\n")
    res = CliRunner().invoke(app, ["execute", "--scenario", "a", "--plan", str(bad)])
    assert res.exit_code == 1
    assert "out of reach" in res.output


def test_scene_png(tmp_path: Path) -> None:
    out = tmp_path / "scene.png"
    res = CliRunner().invoke(
        app, ["scene", "--scenario", "c1", "--out", str(out), "--width", "160", "--height", "120"]
    )
    assert res.exit_code == 0, res.output
    data = out.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 2000


def test_same_result_under_other_hash_seeds() -> None:
    outs = []
    for seed in ("1", "2"):
        env = dict(os.environ, PYTHONHASHSEED=seed, PYTHONPATH=str(REPO))
        proc = subprocess.run(
            [sys.executable, "-m", "metaskill.cli", "oracle", "--scenario", "b", "--json"],
            capture_output=True,
            text=True,
            env=env,
            cwd=REPO,
            check=True,
        )
        data = json.loads(proc.stdout)
        data.pop("wall_s")
        outs.append(data)
    assert outs[0] == outs[1] and outs[0]["success"]


def test_benchmark_figures() -> None:
    report = run_sim_benchmark(repeats=1, restores=50)
    assert 0 < report["restore_state_ms"] < 1.0  # type: ignore[operator]
    assert 0 < report["scene_build_s"] < 2.0  # type: ignore[operator]
    assert set(report["skills"]) == {"grasp", "grasp-part", "move", "nav-in-reach", "place"}  # type: ignore[arg-type]
