"""The scene's initial domain is the whole model: with every planner, no plan reaches from a place
the robot left, stands in two places or drives holding a drawer, and the plans there execute."""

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
            # holding a drawer away from it: a held part keeps the robot where it stands
            (pos("in-hand", "drawer1", R), pos("at", "cube1", R)),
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


def test_a_knowledge_base_stored_before_plans_with_todays_skills(fresh: Sim) -> None:
    from dataclasses import replace
    from pathlib import Path

    from domains_store.model import Action, MetaAction, MetaStep, Param
    from domains_store.serialize import loads
    from scenarios.knowledge import with_current_skills

    old = loads((Path(__file__).parents[2] / "data" / "kb_after_c1.json").read_text())
    assert not old.domain.action("nav-in-reach").universal_deletes, "stored before the change"
    # a meta-action of those days that walks: it claimed nothing of reach
    walk = MetaAction(
        Action("walk-1", (Param("?to", "navgoal"),), (), (pos("at", "?to", R),)),
        (
            MetaStep(
                "nav-in-reach",
                (("?goal_pos", "?to"),),
                (("?current_pos", "origin"), ("?gid", "grasp0"), ("?rob", R)),
            ),
        ),
    )
    old = replace(old, domain=old.domain.with_meta_action(walk))
    goal = (pos("in-reach", "lid1", R), pos("in-reach", "cube1", R))
    init = _init(fresh)
    planner = make_planner(cache=False)
    try:
        before = planner.solve(PlanningTask.from_kb(old.on_scene_objects(fresh.kb), init, goal))
        now = with_current_skills(old)
        after = planner.solve(PlanningTask.from_kb(now.on_scene_objects(fresh.kb), init, goal))
    finally:
        planner.close()
    assert before.solved, "the old model let the robot reach from two places"
    assert not after.solved
    assert now.domain.action("nav-in-reach") == fresh.kb.domain.action("nav-in-reach")
    forgets = {str(u) for u in now.domain.action("walk-1").universal_deletes}
    assert forgets == {
        "(forall (?any - navgoal) (not (in-reach ?any robot1)))",
        "(forall (?any - navgoal) (not (at ?any robot1)))",
    }
    assert [m.name for m in now.domain.meta_actions] == [m.name for m in old.domain.meta_actions]
    assert with_current_skills(now) is now, "nothing to bring up to date twice"


def test_a_stored_meta_action_that_grasps_a_drawer_learns_what_a_held_part_means(
    fresh: Sim,
) -> None:
    from dataclasses import replace
    from pathlib import Path

    from domains_store.model import Action, MetaAction, MetaStep, Param, neg
    from domains_store.serialize import loads
    from scenarios.knowledge import with_current_skills

    old = loads((Path(__file__).parents[2] / "data" / "kb_after_c1.json").read_text())
    assert not old.domain.has_action("grasp-part"), "stored before grasp-part"
    nav = ("nav-in-reach", ("?current_pos", "?gid", "?rob"))
    hidden = (("?gid", "grasp0"), ("?rob", R))

    def walk(to: str, frm: str) -> MetaStep:
        return MetaStep(nav[0], (("?goal_pos", to), ("?current_pos", frm)), hidden)

    grab = MetaStep("grasp", (("?obj", "?d"),), hidden)
    pull = MetaStep("move", (("?obj", "?d"),), (*hidden, ("?distance", 0.28)))
    params = (Param("?d", "item-part"), Param("?c", "item-loose"), Param("?from", "navgoal"))
    # drives to the drawer, opens it, drives to the cube: needs the hand free of parts
    opens = MetaAction(
        Action("open-then-go-1", params, (), (pos("at", "?c", R),)),
        (walk("?d", "?from"), grab, pull, walk("?c", "?d")),
    )
    # drives to the drawer and grasps it: ends holding it
    holds = MetaAction(
        Action("go-and-hold-1", params[:1] + params[2:], (), (pos("in-hand", "?d", R),)),
        (walk("?d", "?from"), grab),
    )
    domain = old.domain.with_meta_action(opens).with_meta_action(holds)
    now = with_current_skills(replace(old, domain=domain))
    assert now.domain.action("grasp-part") == fresh.kb.domain.action("grasp-part")
    upgraded = now.domain.meta_action("open-then-go-1")
    assert upgraded is not None
    assert [s.action for s in upgraded.steps] == [
        "nav-in-reach",
        "grasp-part",
        "move",
        "nav-in-reach",
    ]
    assert neg("holding-part", R) in upgraded.action.preconditions
    assert neg("holding-part", R) in upgraded.action.effects
    held = now.domain.meta_action("go-and-hold-1")
    assert held is not None and pos("holding-part", R) in held.action.effects
    # a plan cannot drive on while the meta-action's drawer is held
    init = _init(fresh)
    planner = make_planner(cache=False)
    try:
        goal = (pos("in-hand", "drawer1", R), pos("at", "cube1", R))
        task = PlanningTask.from_kb(now.on_scene_objects(fresh.kb), init, goal)
        assert not planner.solve(task, 60).solved
    finally:
        planner.close()
    assert with_current_skills(now) is now


@pytest.mark.parametrize("scene", ["rearrangement", "workshop"])
def test_the_deny_listing_methods_draw_only_place_and_move(scene: str) -> None:
    """The paper's key actions are placements and moves (completion adds the rest): every other
    skill of the scene's domain, the grasp of a part too, is on its deny-list."""
    from scenarios.catalog import get_scene
    from scenarios.knowledge import scene_kb

    actions = {a.name for a in scene_kb(scene).domain.actions}
    assert actions - set(get_scene(scene).vocabulary.denylist) == {"place", "move"}
