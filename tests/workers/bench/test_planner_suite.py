"""The planner suite benchmark: which files make tasks, and the generated suite."""

from __future__ import annotations

from pathlib import Path

from domains_store import parse_domain, parse_problem
from workers.bench.planner_suite import find_tasks
from workers.bench.suite_gen import generate


def test_suite_pairs_problems_with_their_domains(tmp_path: Path) -> None:
    (tmp_path / "a").mkdir()
    for name in ("domain.pddl", "p1.pddl", "p2.pddl"):
        (tmp_path / "a" / name).write_text("(define)")
    (tmp_path / "b").mkdir()
    for name in ("x.pddl", "x-domain.pddl", "domain_y.pddl", "y.pddl", "lonely.pddl"):
        (tmp_path / "b" / name).write_text("(define)")
    tasks = {t.name: t.domain.name for t in find_tasks(tmp_path)}
    assert tasks == {
        "a/p1": "domain.pddl",
        "a/p2": "domain.pddl",
        "b/x": "x-domain.pddl",
        "b/y": "domain_y.pddl",
    }


def test_generated_suite_parses_and_is_reproducible(tmp_path: Path) -> None:
    first = generate(tmp_path / "one", seed=3)
    second = generate(tmp_path / "two", seed=3)
    assert [p.read_text() for p in first] == [p.read_text() for p in second]
    for task in find_tasks(tmp_path / "one"):
        domain = parse_domain(task.domain.read_text())
        problem = parse_problem(task.problem.read_text(), domain)
        assert problem.minimize_cost == (task.name.split("/")[0] == "courier")
