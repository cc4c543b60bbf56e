"""Execution verifies every declared effect in the world and names the first one missing."""

from __future__ import annotations

import pytest

from domains_store.model import Action, MetaAction, MetaStep, Param, Position, neg, pos
from tests.workers.sim.conftest import Sim
from workers.execution import execute_plan

pytestmark = pytest.mark.sim

R = "robot1"


def _kb_with_place_on_table(sim: Sim) -> object:
    """The KB plus a learned-style meta-action `place-on-table` claiming (on table ?obj)."""
    kb = sim.kb
    place = kb.domain.action("place")
    action = Action(
        "place-on-table",
        parameters=(
            Param("?obj", "item-graspable"),
            Param("?pos", "position"),
            Param("?gid", "grasp_id"),
            Param("?rob", "robot"),
        ),
        preconditions=place.preconditions,
        effects=(*place.effects, pos("on", "table", "?obj")),
    )
    step = MetaStep(
        "place", (("?obj", "?obj"), ("?pos", "?pos"), ("?gid", "?gid"), ("?rob", "?rob"))
    )
    meta = MetaAction(action, (step,))
    return kb.__class__(
        domain=kb.domain.with_meta_action(meta),
        objects=kb.objects,
        positions=(
            *kb.positions,
            Position("t-edge", (3.85, 0.0, 0.70)),
            Position("t-on", (2.7, 0.05, 0.70)),
        ),
        scene=kb.scene,
    )


def _plan(target: str) -> list[tuple[str, ...]]:
    return [
        ("nav-in-reach", "origin", "cube1", "grasp0", R),
        ("grasp", "cube1", "grasp0", R),
        ("nav-in-reach", "cube1", target, "grasp0", R),
        ("place-on-table", "cube1", target, "grasp0", R),
    ]


def test_a_place_that_misses_the_table_edge_is_caught(fresh: Sim) -> None:
    kb = _kb_with_place_on_table(fresh)
    report = execute_plan(fresh.world, kb, _plan("t-edge"), (pos("on", "table", "cube1"),))  # type: ignore[arg-type]
    f = report.failed
    assert f is not None and f.index == 3
    assert f.failed_effect == pos("on", "table", "cube1")
    assert fresh.world.bounding_box("cube1")[0][2] < 0.1, "the cube fell to the floor"
    assert not report.goal_reached


def test_the_same_action_on_the_table_verifies(fresh: Sim) -> None:
    kb = _kb_with_place_on_table(fresh)
    report = execute_plan(fresh.world, kb, _plan("t-on"), (pos("on", "table", "cube1"),))  # type: ignore[arg-type]
    assert report.success and report.goal_reached


def test_a_basic_effect_that_does_not_happen_is_caught(fresh: Sim) -> None:
    """A (wrong) grasp schema that claims the object ends up on the cupboard."""
    kb = fresh.kb
    lying = Action(
        "grasp",
        parameters=kb.domain.action("grasp").parameters,
        preconditions=(),
        effects=(
            neg("empty-hand", "?rob"),
            pos("in-hand", "?obj", "?rob"),
            pos("on", "cupboard", "?obj"),
        ),
    )
    domain = kb.domain.__class__(
        name=kb.domain.name,
        types=kb.domain.types,
        predicates=kb.domain.predicates,
        actions=tuple(lying if a.name == "grasp" else a for a in kb.domain.actions),
        constants=kb.domain.constants,
        requirements=kb.domain.requirements,
    )
    kb2 = kb.__class__(domain=domain, objects=kb.objects, positions=kb.positions, scene=kb.scene)
    plan = [("nav-in-reach", "origin", "cube1", "grasp0", R), ("grasp", "cube1", "grasp0", R)]
    report = execute_plan(fresh.world, kb2, plan)
    assert report.failed is not None and report.failed.failed_effect == pos(
        "on", "cupboard", "cube1"
    )


def test_a_navigation_forgets_every_other_place_and_reach_and_the_world_agrees(
    fresh: Sim,
) -> None:
    nav = fresh.kb.domain.action("nav-in-reach")
    assert {str(u) for u in nav.universal_deletes} == {
        "(forall (?any - navgoal) (not (in-reach ?any ?rob)))",
        "(forall (?any - navgoal) (not (at ?any ?rob)))",
    }
    assert nav.unchecked_effects == (), "no literal delete to leave unverified"
    # a moved drawer is not known to be in reach; the world may still reach it: unchecked
    move = fresh.kb.domain.action("move")
    assert neg("in-reach", "?obj", "?rob") in move.unchecked_effects
    report = execute_plan(
        fresh.world,
        fresh.kb,
        [
            ("nav-in-reach", "origin", "cube1", "grasp0", R),
            ("nav-in-reach", "cube1", "lego", "grasp0", R),
        ],
    )
    assert report.success
    # one place at a time: the robot is at the lego, no longer at the cube it left
    assert fresh.holds("at", "lego", R)
    assert not fresh.holds("at", "cube1", R)
    assert not fresh.holds("at", "origin", R)
