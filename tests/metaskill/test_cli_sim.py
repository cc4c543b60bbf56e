"""The command line on the simulated scene: the oracle's summary, a learned plan executed with
its knowledge (a file or a stored version), and the learned knowledge exported to plain Fast
Downward."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from typer.testing import CliRunner

from domains_store.db import upgrade
from domains_store.db.store import commit_version
from domains_store.serialize import loads
from metaskill.cli import app
from tests.metaskill.test_cli import _fast_downward

pytestmark = pytest.mark.sim

REPO = Path(__file__).resolve().parents[2]
#: the knowledge after (c1) was learned: meta-actions place-on-1, place-inside-1 and their
#: positions pos-1-1 (where the lid goes) and pos-1-2 (inside container1)
KB_C1 = REPO / "tests" / "data" / "kb_after_c1.json"
LEARNED_PLAN = """\
(nav-in-reach origin lid1 grasp0 robot1)
(grasp lid1 grasp0 robot1)
(nav-in-reach lid1 pos-1-1 grasp0 robot1)
(place-on-1 pos-1-1 robot1 lid1 grasp0 container1 table)
(nav-in-reach pos-1-1 cube1 grasp0 robot1)
(grasp cube1 grasp0 robot1)
(nav-in-reach cube1 pos-1-2 grasp0 robot1)
(place-inside-1 pos-1-2 robot1 cube1 grasp0 container1 lid1 table)
"""


def test_oracle_prints_a_summary_unless_json() -> None:
    human = CliRunner().invoke(app, ["oracle", "--scenario", "a"])
    assert human.exit_code == 0, human.output
    assert human.stdout.startswith("oracle (a): 4 steps, goal reached")
    assert "simulated" in human.stdout and "{" not in human.stdout
    data = json.loads(CliRunner().invoke(app, ["oracle", "--scenario", "a", "--json"]).stdout)
    assert data["success"] is True and data["steps"] == 4


def test_execute_runs_a_learned_plan_with_its_knowledge(tmp_path: Path) -> None:
    plan = tmp_path / "plan.txt"
    plan.write_text(LEARNED_PLAN)
    without = CliRunner().invoke(app, ["execute", "--scenario", "c1", "--plan", str(plan)])
    assert without.exit_code == 1 and "pos-1-1" in without.stdout  # the scene does not know it
    res = CliRunner().invoke(
        app, ["execute", "--scenario", "c1", "--plan", str(plan), "--kb", str(KB_C1), "--json"]
    )
    assert res.exit_code == 0, res.output
    out = json.loads(res.stdout)
    assert out["goal_reached"] is True and out["steps_executed"] == 8
    # the same knowledge as stored version 1 of a domain in a `serve` data folder
    data = tmp_path / "data"
    data.mkdir()
    url = f"sqlite:///{data / 'metaskill.sqlite'}"
    upgrade(url)
    from domains_store.db import make_engine, make_sessionmaker
    from domains_store.db.store import ensure_domain

    engine = make_engine(url)
    sessions = make_sessionmaker(engine)
    with sessions() as s:
        ensure_domain(s, "rearrangement", "rearrangement")
    commit_version(
        sessions, "rearrangement", loads(KB_C1.read_text()), base_number=None, message="c1"
    )
    engine.dispose()
    stored = CliRunner().invoke(
        app,
        [
            "execute",
            "--scenario",
            "c1",
            "--plan",
            str(plan),
            "--version",
            "1",
            "--data-dir",
            str(data),
        ],
        env={"DATABASE_URL": None},
    )
    assert stored.exit_code == 0, stored.output
    assert "all 8 steps executed; goal reached" in stored.stdout
    missing = CliRunner().invoke(
        app,
        [
            "execute",
            "--scenario",
            "c1",
            "--plan",
            str(plan),
            "--version",
            "9",
            "--data-dir",
            str(data),
        ],
        env={"DATABASE_URL": None},
    )
    assert missing.exit_code == 2 and "9" in missing.stderr


def test_learn_then_execute_and_export_the_learned_plan(tmp_path: Path) -> None:
    """The README's tour: learn (c1) with its demonstration, run the learned plan with the
    learned knowledge, and export the knowledge for Fast Downward's own driver."""
    kb, plan = tmp_path / "c1.json", tmp_path / "c1.plan"
    res = CliRunner().invoke(
        app,
        ["explore", "--scenario", "c1", "--method", "OD", "--budget", "120",
         "--out", str(kb), "--plan-out", str(plan)],
    )  # fmt: skip
    assert res.exit_code == 0, res.output
    assert res.stdout.startswith("learned")
    run = CliRunner().invoke(
        app, ["execute", "--scenario", "c1", "--kb", str(kb), "--plan", str(plan), "--json"]
    )
    assert run.exit_code == 0, run.output
    assert json.loads(run.stdout)["goal_reached"] is True
    out = tmp_path / "pddl"
    res = CliRunner().invoke(
        app, ["export", "--kb", str(kb), "--scenario", "c1", "--out", str(out)]
    )
    assert res.exit_code == 0, res.output
    assert "plan with: " in res.stdout
    problem = (out / "problem.pddl").read_text()
    assert "without in-reach" in problem
    steps = _fast_downward(out / "domain.pddl", out / "problem.pddl", tmp_path)
    assert steps[-1][0].startswith("place-inside-"), steps


def test_bench_explore_progress_on_a_terminal_and_json(tmp_path: Path) -> None:
    from tests.metaskill.test_cli import _on_a_terminal, _run

    args = ["bench", "explore", "--methods", "OFL", "--scenarios", "a", "--runs", "1",
            "--budget", "1", "--out", str(tmp_path / "grid")]  # fmt: skip
    code, out, terminal = _on_a_terminal(args)
    assert code == 0 and "| a | OFL |" in out, out
    assert b"runs" in terminal and b"OFL (a) seed 0" in terminal, terminal
    res = _run([*args, "--json"])  # resumed: nothing left to run, the report again
    assert res.returncode == 0, res.stderr
    # nothing drawn (only PyBullet's own start-up line, which it prints at import)
    assert [line for line in res.stderr.splitlines() if "pybullet build time" not in line] == []
    data = json.loads(res.stdout)
    assert data["results"].endswith("results.jsonl") and Path(data["figure"]).exists()
    (row,) = data["summary"]
    assert (row["scenario"], row["method"], row["runs"]) == ("a", "OFL", 1)


def test_certify_runs_every_planners_plan_for_sampled_goals() -> None:
    res = CliRunner().invoke(app, ["certify", "--kb", str(KB_C1), "--samples", "60", "--json"])
    assert res.exit_code == 0, res.output
    data = json.loads(res.stdout)
    assert data["sampled"] > 6 and data["planned"] >= 1, data
    assert data["sound"] and data["executed_ok"] == data["plans"] >= 4
    assert set(data["by_planner"]) == {
        "fast-downward",
        "fd-lama-first",
        "fd-astar-lmcut",
        "fd-shuffled",
    }
    planned = [g["goal"] for g in data["goals"] if g["planned"]]
    assert "(inside container1 cube1)" in planned
    missing = CliRunner().invoke(app, ["certify"])
    assert missing.exit_code == 2 and "--kb" in missing.stderr
