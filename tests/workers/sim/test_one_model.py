"""The scene's initial domain is the whole model: with every planner, no plan reaches from a place
the robot left or stands in two places, and the plans there are execute."""

from __future__ import annotations

import pytest

from domains_store.model import Atom, pos
from workers.explore.observation import observe_state
from workers.explore.scene_info import volatile_predicates
from workers.explore.verification import execute_from
from workers.planning.base import PlanningTask
from workers.planning.registry import available_planners, make_planner

from .conftest import Sim

R = "robot1"


def _init(sim: Sim) -> frozenset[Atom]:
    names = sorted(o for o, _ in sim.kb.all_objects())
    return observe_state(sim.world, sim.kb, names, volatile_predicates(sim.kb))


def test_the_observed_start_names_one_place_and_no_reach(fresh: Sim) -> None:
    init = _init(fresh)
    assert [a for a in init if a.predicate == "at"] == [Atom("at", ("origin", R))]
    assert not [a for a in init if a.predicate == "in-reach"]


@pytest.mark.parametrize("name", available_planners())
def test_no_planner_finds_a_plan_with_two_places_or_a_stale_reach(fresh: Sim, name: str) -> None:
    init = _init(fresh)
    planner = make_planner(name, cache=False)
    try:
        for goal in (
            # in reach of two things at once: only by keeping the first after walking away
            (pos("in-reach", "lid1", R), pos("in-reach", "cube1", R)),
            # at two places at once
            (pos("at", "cube1", R), pos("at", "lid1", R)),
            # holding the cube while in reach of it from the lid's place: it walked away
            (pos("in-hand", "cube1", R), pos("at", "lid1", R), pos("in-reach", "cube1", R)),
        ):
            result = planner.solve(PlanningTask.from_kb(fresh.kb, init, goal), 60)
            assert not result.solved, f"{name} planned {goal}: {result.plan}"
    finally:
        planner.close()


@pytest.mark.parametrize("name", available_planners())
def test_every_planners_plan_for_a_basic_goal_executes(fresh: Sim, name: str) -> None:
    init = _init(fresh)
    goal = (pos("in-hand", "cube1", R), pos("at", "lid1", R))
    planner = make_planner(name, cache=False)
    try:
        result = planner.solve(PlanningTask.from_kb(fresh.kb, init, goal), 60)
    finally:
        planner.close()
    assert result.solved, result.message
    plan = tuple(tuple(s) for s in result.plan)
    run = execute_from(fresh.kb, fresh.world, goal, plan, fresh.initial, init)
    assert run.reached, f"{name}: {run.message}"
