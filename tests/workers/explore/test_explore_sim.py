"""Exploration in the PyBullet scene (bounded budgets; a few tens of seconds in all)."""

from __future__ import annotations

from pathlib import Path

import pytest

from domains_store import loads, parse_literals
from workers.explore.api import Demonstration, GoalRequest, run_goal
from workers.worlds import open_scene

pytestmark = [pytest.mark.sim, pytest.mark.slow]

#: The knowledge after scenario (c1), made by this project's explorer with
#: `metaskill explore --scenario c1 --method OD --seed 1 --out tests/data/kb_after_c1.json`.
PRIOR_C1 = Path(__file__).resolve().parents[2] / "data" / "kb_after_c1.json"


def test_scenario_a_with_a_demonstration_learns_and_then_plans() -> None:
    world, kb = open_scene("rearrangement")
    try:
        goal = tuple(parse_literals("(on cupboard cube1)"))
        demo = Demonstration.parse("place obj=cube1")
        out = run_goal(
            kb, world, GoalRequest(goal, method="OD", budget_s=240, seed=0, demonstration=demo)
        )
        assert out.status == "learned", out.message
        assert "demonstration" in out.message
        assert len(out.new_actions) == 1
        meta = out.kb.domain.meta_action(out.new_actions[0])
        assert meta is not None and [s.action for s in meta.steps] == ["place"]
        assert any(lit.atom.predicate == "on" for lit in meta.action.effects)
        assert meta.parameterizations  # the learned position is tied to what it was verified with
        assert out.solved_by_planning_after
        again = run_goal(out.kb, world, GoalRequest(goal, budget_s=30))
        assert again.status == "solved_by_planning"
        assert any(step[0] == out.new_actions[0] for step in again.plan)
    finally:
        world.close()


def test_c2_from_the_c1_prior_takes_the_generalization_path() -> None:
    world, _ = open_scene("rearrangement")
    prior = loads(PRIOR_C1.read_text())
    try:
        goal = tuple(parse_literals("(inside container1 duck)"))
        events: list[dict] = []
        out = run_goal(
            prior,
            world,
            GoalRequest(goal, method="OFL", budget_s=240, seed=0),
            on_event=events.append,
        )
        assert out.status == "learned", out.message
        assert "generalize" in out.message
        assert out.new_actions == []
        assert "place-inside-1" in out.changed_actions
        candidates = [e for e in events if e["type"] == "generalization_candidate"]
        assert candidates and candidates[0]["action"] == "place-inside-1"
        # The duck now carries the type the learned action asks for, and plans reach the goal.
        cube_type = next(
            p.type for p in prior.domain.action("place-inside-1").parameters if p.name == "?cube1"
        )
        assert cube_type in out.kb.object_types["duck"]
        assert out.solved_by_planning_after
    finally:
        world.close()
