"""`metaskill bench lifelong` on the physics-free pantry: one knowledge base through a
curriculum, nothing forgotten; bad curricula fail before anything runs, naming the line."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from scenarios.knowledge import scene_variants
from workers.bench.lifelong import (
    CurriculumError,
    read_curriculum,
    run_lifelong,
    schedule,
    table_curriculum,
)
from workers.worlds import open_scene

CURRICULUM = """# goals to learn, one the robot can plan for, one in a variant with other objects
(inside container1 cube1)
(inside container2 duck)
(holding cube2)
(inside container2 can) variant=open
"""


def _kb_for(variant: str):  # type: ignore[no-untyped-def]
    world, kb = open_scene("pantry", variant or None)
    world.close()
    return kb


@pytest.fixture(scope="module")
def pantry_kb():  # type: ignore[no-untyped-def]
    return _kb_for("")


def test_the_curriculum_file_is_checked_line_by_line(pantry_kb) -> None:  # type: ignore[no-untyped-def]
    goals = read_curriculum(CURRICULUM, _kb_for, scene_variants("pantry"))
    assert [g.variant for g in goals] == ["", "", "", "open"]
    assert goals[0].text == "(inside container1 cube1)"
    cases = {
        "(inside container1 ghost)\n": "line 1: unknown object 'ghost'",
        "\n(flying cube1)\n": "line 2: unknown predicate 'flying'",
        "(holding cube1) variant=nowhere\n": "line 1: unknown variant 'nowhere'",
        "(holding cube1) colour=red\n": "line 1: unknown option 'colour'",
        "(holding cube1 cube2)\n": "line 1: holding takes 1",
        "zz\n": "line 1: unknown scenario 'zz'",
        "(holding cube1\n": "line 1: unbalanced",
        "# nothing\n": "no goal",
    }
    for text, message in cases.items():
        with pytest.raises(CurriculumError, match=message.replace("(", r"\(")):
            read_curriculum(text, _kb_for, scene_variants("pantry"))


def test_the_default_curriculum_is_the_scenario_table() -> None:
    scene, goals = table_curriculum()
    assert scene == "rearrangement"
    assert [g.label for g in goals][:3] == ["a", "b", "c1"]
    assert {g.variant for g in goals} >= {"", "d-cube", "d-duck"}
    order = schedule(goals, 2, 0)
    assert [g.label for p, g, _ in order if p == 0] == [g.label for g in goals]
    assert len(order) == 3 * len(goals) and len({s for _, _, s in order}) == len(order)
    assert [g.label for p, g, _ in order if p == 1] != [g.label for g in goals]


def test_one_knowledge_base_through_the_curriculum_forgets_nothing(pantry_kb) -> None:  # type: ignore[no-untyped-def]
    goals = read_curriculum(CURRICULUM, _kb_for, scene_variants("pantry"))
    rows: list[dict[str, object]] = []
    report = run_lifelong("pantry", goals, passes=2, budget_s=30, seed=0, on_row=rows.append)
    assert report["goals"] == 4 and len(rows) == 12
    first = rows[:4]
    assert [r["status"] for r in first] == [
        "learned",
        "learned",
        "solved_by_planning",
        "learned",  # the learned action generalized to the can, in the other variant
    ]
    assert report["later_passes_solved_by_planning"] == report["later_passes_total"] == 8
    assert report["retention"] == report["retention_total"] == 4
    assert report["versions"] == 4
    kb = report["final_kb"]
    assert {g.goal_text for g in kb.goals} >= {"(inside container1 cube1)", "(holding cube2)"}
    # learned in the variant without a duck, the duck's learned role is still known
    assert any(t.startswith("item-") and t != "item" for t in kb.object_types["duck"])


def test_cli_json_and_outputs(tmp_path: Path) -> None:
    goals = tmp_path / "goals.txt"
    goals.write_text("(inside container1 cube1)\n(holding cube2)\n")
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "metaskill.cli", "bench", "lifelong", "--scene", "pantry"]
    cmd += ["--goals", str(goals), "--passes", "1", "--budget", "20", "--json", "--out", str(out)]
    res = subprocess.run([*cmd, "--clock", "cpu"], capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr
    report = json.loads(res.stdout)
    keys = {
        "goals",
        "learned",
        "reached",
        "first_pass_explore_s",
        "later_passes_solved_by_planning",
    }
    keys |= {"later_passes_total", "retention", "retention_total", "versions", "rows"}
    assert keys <= set(report)
    assert report["clock"] == "cpu"
    assert report["retention"] == report["retention_total"] == 2
    for name in ("rows.jsonl", "report.json", "table.md", "figure.png", "knowledge.json"):
        assert (out / name).is_file(), name
    # what each goal started from, to replay it
    assert sorted(p.name for p in (out / "knowledge").iterdir())[:2] == [
        "before-000.json",
        "before-001.json",
    ]
    assert "retention: 2/2" in (out / "table.md").read_text()
    bad = tmp_path / "bad.txt"
    bad.write_text("(holding cube2)\n(inside container1 nothing)\n")
    res = subprocess.run(
        [*cmd[:7], "--goals", str(bad)], capture_output=True, text=True, timeout=120, check=False
    )
    assert res.returncode == 2 and "line 2: unknown object 'nothing'" in res.stderr


def test_a_curriculum_goal_is_checked_as_the_api_checks_one(pantry_kb) -> None:  # type: ignore[no-untyped-def]
    from domains_store.validation import Invalid, parse_goal

    for goal in ("(inside cube1 cube2)", "(holding cube1 cube2)", "(= cube1 cube1)"):
        with pytest.raises(Invalid) as api:
            parse_goal(goal, pantry_kb)
        expected = "line 1: " + str(api.value).removeprefix("goal: ")
        with pytest.raises(CurriculumError) as curriculum:
            read_curriculum(goal + "\n", _kb_for, scene_variants("pantry"))
        assert str(curriculum.value) == expected
