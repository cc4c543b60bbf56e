"""`metaskill explore --portfolio K`: K processes with seeds seed..seed+K-1; the first that
learns wins, its knowledge is written, the others are stopped."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

from metaskill.portfolio import member_argv

REPO = Path(__file__).resolve().parents[2]


def test_a_member_gets_its_own_seed_outputs_and_json() -> None:
    argv = ["--scenes", "s", "explore", "--goal", "(g a)", "--portfolio", "3", "--seed=4"]
    argv += ["--out", "kb.json", "--plan-out=p.plan", "--json", "--budget", "9"]
    got = member_argv(argv, 5, Path("m.json"), Path("m.plan"))
    assert got[:5] == ["--scenes", "s", "explore", "--goal", "(g a)"]
    assert "--portfolio" not in got and "kb.json" not in got and "--seed=4" not in got
    assert got[5:] == [
        "--budget",
        "9",
        "--seed",
        "5",
        "--out",
        "m.json",
        "--plan-out",
        "m.plan",
        "--json",
    ]


def test_the_first_member_that_learns_wins(tmp_path: Path) -> None:
    out = tmp_path / "kb.json"
    cmd = [sys.executable, "-m", "metaskill", "explore", "--scene", "pantry"]
    cmd += ["--goal", "(inside container1 cube1)", "--budget", "60", "--portfolio", "3"]
    cmd += ["--seed", "2", "--out", str(out), "--json"]
    done = subprocess.run(cmd, cwd=REPO, capture_output=True, timeout=180)
    assert done.returncode == 0, done.stderr.decode()[-2000:]
    result = json.loads(done.stdout)
    assert result["success"] and result["status"] == "learned"
    assert result["portfolio"]["members"] == 3 and result["portfolio"]["seeds"] == [2, 3, 4]
    assert result["portfolio"]["winner_seed"] in (2, 3, 4)
    assert json.loads(out.read_text())["domain"]  # the winner's knowledge
    # an unreachable goal: no member wins, exit 1, nothing written
    miss = tmp_path / "none.json"
    cmd = [sys.executable, "-m", "metaskill", "explore", "--scene", "pantry", "--json"]
    cmd += ["--goal", "(inside container1 container2)", "--budget", "2", "--portfolio", "2"]
    cmd += ["--out", str(miss)]
    done = subprocess.run(cmd, cwd=REPO, capture_output=True, timeout=180)
    assert done.returncode == 2 and not miss.exists(), done.stdout.decode()[-500:]
    assert "container2" in done.stderr.decode()  # the members' reason, said once


def test_the_prediction_is_the_median_minimum_of_k_runs() -> None:
    from metaskill.commands.bench_portfolio import predicted_min

    assert predicted_min([1.0, 2.0, 3.0, 4.0], 1) == 2.5
    # pairs: mins 1,1,1,2,2,3 -> median 1.5
    assert predicted_min([1.0, 2.0, 3.0, 4.0], 2) == 1.5


def test_bench_portfolio_measures_and_predicts(tmp_path: Path) -> None:
    out = tmp_path / "p.json"
    cmd = [sys.executable, "-m", "metaskill", "bench", "portfolio", "--scenarios", "a"]
    cmd += ["--k", "1,2", "--runs", "1", "--budget", "30", "--out", str(out), "--json"]
    done = subprocess.run(cmd, cwd=REPO, capture_output=True, timeout=600)
    assert done.returncode == 0, done.stderr.decode()[-2000:]
    row = json.loads(out.read_text())["scenarios"]["a"]
    assert row["single"]["runs"] == 2 and len(row["single"]["walls_s"]) == 2
    assert (
        row["k2"]["runs"] == 1 and row["k2"]["speedup"] > 0 and row["k2"]["predicted_speedup"] > 0
    )
