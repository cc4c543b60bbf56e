"""A domain whose constants the problem never lists, planned through every entry point: the
`metaskill plan` CLI (fast path and full CLI), the suite benchmark, and exploration. (The
service path is in tests/app/test_flow.py.)"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest
from typer.testing import CliRunner

from domains_store import parse_domain, parse_literals, parse_problem
from domains_store.model import KnowledgeBase
from metaskill.cli import app
from metaskill.plan_command import fast_main
from workers.bench.planner_suite import run_suite
from workers.explore.api import GoalRequest, run_goal
from workers.planning.validate import validate_plan
from workers.symbolic.world import SymbolicWorld

DATA = Path(__file__).resolve().parents[2] / "data" / "pddl"
LAMPS = DATA / "lamps"
EXPECTED = [["switch-on"], ["feed", "mains", "lamp1"], ["feed", "lamp1", "lamp2"]]


def _args(as_json: bool = True) -> list[str]:
    args = ["--domain", str(LAMPS / "domain.pddl"), "--problem", str(LAMPS / "chain.pddl")]
    return [*args, "--json"] if as_json else args


def test_cli_fast_path_plans_with_constants(capsys: pytest.CaptureFixture[str]) -> None:
    assert fast_main(_args()) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["status"] == "solved" and out["plan"][:3] == EXPECTED


def test_full_cli_plans_with_constants() -> None:
    result = CliRunner().invoke(app, ["plan", *_args(as_json=False)])
    assert result.exit_code == 0, result.output
    assert "(feed mains lamp1)" in result.output


def test_cli_bad_input_is_reported_not_planned(tmp_path: Path) -> None:
    assert fast_main(["--domain", "x.pddl"]) is None  # usage errors go to the full CLI
    bad = tmp_path / "domain.pddl"
    bad.write_text("(define (domain d) (:derived (p) (q)))")
    result = CliRunner().invoke(app, ["plan", "--domain", str(bad), "--problem", str(bad)])
    assert result.exit_code == 2 and "derived predicates" in result.output


def test_suite_benchmark_plans_and_validates_both(tmp_path: Path) -> None:
    shutil.copytree(LAMPS, tmp_path / "lamps")
    report = run_suite(tmp_path, timeout_s=60)
    (row,) = report.rows
    assert row.task == "lamps/chain"
    assert row.ours.status == "solved" and row.ours.valid, row.ours
    assert row.driver.status == "solved" and row.driver.valid, row.driver
    summary = report.summary()
    assert summary["wrong_unsolvable"] == 0 and summary["ours_valid"] == 1
    cli = CliRunner().invoke(app, ["bench", "planner", "--suite", str(tmp_path), "--json"])
    assert cli.exit_code == 0, cli.output
    assert json.loads(cli.output)["summary"]["ours_solved"] == 1


def test_exploration_plans_with_constants() -> None:
    domain = parse_domain((LAMPS / "domain.pddl").read_text())
    problem = parse_problem((LAMPS / "chain.pddl").read_text(), domain)
    world = SymbolicWorld(domain, problem)
    kb = KnowledgeBase(domain, problem.objects, scene="pddl")
    goal = tuple(parse_literals("(powered lamp3)"))
    outcome = run_goal(kb, world, GoalRequest(goal, method="OFL", budget_s=30))
    assert outcome.status == "solved_by_planning", outcome.message
    assert [list(s) for s in outcome.plan][:3] == EXPECTED
    assert validate_plan(domain, problem, outcome.plan).valid
