"""The initial KB, problems measured in the live scene, and planning over them."""

from __future__ import annotations

import pytest

from domains_store.model import Atom, pos
from tests.workers.sim.conftest import Sim
from workers.execution import execute_plan
from workers.planning import PlanningTask, make_planner
from workers.sim.knowledge import problem_from_world
from workers.sim.world import SimWorld
from workers.world import World
from workers.worlds import open_scene

pytestmark = pytest.mark.sim


def test_initial_kb(fresh: Sim) -> None:
    kb = fresh.kb
    assert kb.scene == "rearrangement"
    assert [a.name for a in kb.domain.actions] == [
        "grasp",
        "grasp-part",
        "nav-in-reach",
        "nav-at",
        "place",
        "move",
    ]
    assert dict(kb.domain.constants) == {
        "robot1": "robot",
        "origin": "position",
        "grasp0": "grasp_id",
        "grasp1": "grasp_id",
    }
    types = dict(kb.objects)
    assert types["cube1"] == ("item", "item-graspable", "item-loose")
    assert types["table"] == ("item",)
    assert types["drawer1"] == ("item", "item-graspable", "item-part")
    produced = {lit.atom.predicate for a in kb.domain.actions for lit in a.effects if lit.positive}
    assert not produced & {"on", "inside", "open"}, "placement goals start as case C1"


def test_initial_kb_round_trips_through_json(fresh: Sim) -> None:
    from domains_store.serialize import dumps, loads

    assert loads(dumps(fresh.kb)) == fresh.kb


def test_problem_and_plan_from_the_live_scene(fresh: Sim) -> None:
    goal = (pos("in-hand", "cube1", "robot1"),)
    problem = problem_from_world(fresh.world, fresh.kb, goal)
    assert Atom("on", ("table", "cube1")) in problem.init
    assert Atom("empty-hand", ("robot1",)) in problem.init
    assert ("p-c1", ("position",)) in problem.objects
    objects = tuple(fresh.kb.all_objects()) + tuple(
        o for o in problem.objects if o[1] == ("position",)
    )
    planner = make_planner("fast-downward", cache=False)
    try:
        result = planner.solve(PlanningTask(fresh.kb.domain, objects, problem.init, goal), 60)
        inside = planner.solve(
            PlanningTask(
                fresh.kb.domain, objects, problem.init, (pos("inside", "container1", "cube1"),)
            ),
            60,
        )
    finally:
        planner.close()
    assert result.solved and [s[0] for s in result.plan] == ["nav-in-reach", "grasp"]
    assert not inside.solved, "no basic action produces inside"
    report = execute_plan(fresh.world, fresh.kb, result.plan, goal)
    assert report.success and report.goal_reached


def test_worlds_registry_opens_the_simulation() -> None:
    world, _ = open_scene("rearrangement", "d-cube", seed=3)
    try:
        assert isinstance(world, SimWorld) and isinstance(world, World)
        assert world.name == "pybullet"
        assert world.holds(Atom("inside", ("container1", "cube1")))
    finally:
        world.close()
