"""`bench transfer` on the physics-free pantry: a curriculum, its sibling goals and a conjunction
by planning before and after practice, with why planning missed each goal it missed."""

from __future__ import annotations

from typing import Any

from domains_store.pddl_parse import parse_literals
from workers.bench.lifelong import CurriculumGoal
from workers.bench.transfer import run_transfer


def test_practice_reaches_the_siblings_by_planning_and_says_what_missed() -> None:
    curriculum = [
        CurriculumGoal("c", tuple(parse_literals("(inside container1 cube1)"))),
        CurriculumGoal("h", tuple(parse_literals("(holding duck)"))),
    ]
    rows: list[dict[str, Any]] = []
    report = run_transfer(
        "pantry",
        curriculum,
        practice_s=10,
        budget_s=30,
        conjunction_budget_s=10,
        on_row=rows.append,
    )
    assert report["learned"] >= 1 and report["siblings"] >= 3
    assert report["siblings_by_planning_before"] < report["siblings_by_planning_after"]
    assert report["siblings_by_planning_after"] == report["siblings"]
    assert set(report["practice_by_action"]) == {a["action"] for a in report["practice"]["actions"]}
    for goal in report["goals"]["siblings"]:
        assert goal["before"] or goal["why_before"], goal
        assert "why_after" not in goal
    stages = {r["stage"] for r in rows}
    assert {
        "curriculum",
        "sibling-before",
        "practice",
        "sibling-after",
        "conjunction-after",
    } <= stages
    assert report["conjunctions"] == len(report["goals"]["conjunctions"]) >= 1
