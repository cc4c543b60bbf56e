"""Practice on the physics-free pantry: a learned action's siblings, tried with the knowledge so
far; what fits is learned by widening the action, not by copying it; what fails is reported."""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import replace

import pytest

from domains_store.model import (
    Action,
    GoalRecord,
    KnowledgeBase,
    MetaAction,
    MetaStep,
    Param,
    TypeDef,
    neg,
    pos,
)
from scenarios.catalog import get_scene
from scenarios.knowledge import scene_kb
from workers import practice
from workers.explore.goal import GoalOutcome
from workers.explore.verification import Verifier, WorldPool
from workers.planning.registry import make_planner
from workers.world import World
from workers.worlds import open_scene

SCENE_TYPES = frozenset(t.name for t in scene_kb("pantry").domain.types)
VOCABULARY = get_scene("pantry").vocabulary


def learned_kb() -> KnowledgeBase:
    """The pantry's knowledge after the cube was put into container1: an action whose types
    fit those two alone."""
    kb = scene_kb("pantry")
    action = Action(
        "put-inside-9",
        (Param("?i", "item-cube1-9"), Param("?c", "container-c1-9")),
        (pos("holding", "?i"), neg("closed", "?c")),
        (pos("inside", "?c", "?i"), pos("hand-empty"), neg("holding", "?i")),
    )
    meta = MetaAction(action, (MetaStep("put-in", (("?i", "?i"), ("?c", "?c"))),))
    domain = kb.domain.with_types(
        (TypeDef("item-cube1-9", "item"), TypeDef("container-c1-9", "container"))
    ).with_meta_action(meta)
    out = replace(kb, domain=domain, goals=(GoalRecord((pos("inside", "container1", "cube1"),)),))
    out = out.with_object_types("cube1", ["item-cube1-9"])
    return out.with_object_types("container1", ["container-c1-9"])


@pytest.fixture
def pantry() -> Iterator[tuple[World, KnowledgeBase, int]]:
    world, kb = open_scene("pantry")
    yield world, kb, world.save()
    world.close()


def test_siblings_are_its_effects_with_objects_of_the_same_kind(pantry) -> None:  # type: ignore[no-untyped-def]
    world, _, _ = pantry
    goals = practice.sibling_goals(learned_kb(), world, "put-inside-9", VOCABULARY, SCENE_TYPES)
    assert [str(g[0]) for g in goals] == [
        "(inside container1 cube2)",
        "(inside container1 duck)",
        "(inside container2 cube1)",
        "(inside container2 cube2)",
        "(inside container2 duck)",
    ], "every item in every container, but the goal it was learned for"
    assert practice.sibling_goals(learned_kb(), world, "grasp", VOCABULARY, SCENE_TYPES) == []


def _practise(world, initial, kb, **kw):  # type: ignore[no-untyped-def]
    planner = make_planner()
    pool = WorldPool()
    pool.register("", world, initial, None)
    try:
        return practice.practise(
            kb,
            world,
            initial,
            ["put-inside-9"],
            vocabulary=VOCABULARY,
            scene_types=SCENE_TYPES,
            budget_s=60,
            planner=planner,
            verifier=Verifier(pool, planner),
            clock="work",
            **kw,
        )
    finally:
        planner.close()


def test_practice_widens_the_action_and_keeps_every_goal(pantry) -> None:  # type: ignore[no-untyped-def]
    world, _, initial = pantry
    kb = learned_kb()
    seen: list[tuple[str, str, str]] = []
    report = _practise(world, initial, kb, on_goal=lambda *a: seen.append(a))
    (done,) = report.actions
    assert done.ok and not done.failed, done
    assert [g for _, g, _ in seen] == done.ok
    after = report.kb
    # widened, not copied: the same meta-actions, other objects now fit its parameters
    assert [m.name for m in after.domain.meta_actions] == [m.name for m in kb.domain.meta_actions]
    assert "item-cube1-9" in after.object_types["duck"]
    assert "container-c1-9" in after.object_types["container2"]
    # every goal it reached is recorded, the one it was learned for too
    recorded = {g.goal_text for g in after.goals}
    assert set(done.ok) | {"(inside container1 cube1)"} <= recorded
    assert report.message.startswith("practised put-inside-9: ")
    assert "container2 duck" in report.message


def test_a_sibling_ruled_out_is_skipped_and_one_that_fails_is_reported(  # type: ignore[no-untyped-def]
    pantry, monkeypatch
) -> None:
    world, _, initial = pantry
    real = practice.run_goal

    def run_goal(kb, w, request, **kw):  # type: ignore[no-untyped-def]
        if str(request.goal[0]) == "(inside container2 cube2)":  # as if nothing verified
            return GoalOutcome("not_learned", kb, message="nothing verified")
        return real(kb, w, request, **kw)

    monkeypatch.setattr(practice, "run_goal", run_goal)
    report = _practise(
        world, initial, learned_kb(), skip=lambda a, g: g == "(inside container1 duck)"
    )
    (done,) = report.actions
    assert done.skipped == ["(inside container1 duck)"]
    assert "(inside container1 duck)" not in done.ok + done.failed
    assert "(inside container2 cube2)" in done.failed, done
    assert "container2 cube2 failed" in done.summary()
