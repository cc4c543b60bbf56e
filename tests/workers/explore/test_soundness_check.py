"""The soundness check before a commit: another planner's plan with a candidate that fails is a
counterexample; the candidate is repaired from it (a guard, or a new action nothing needs is
left out) or rejected."""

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
    neg,
    pos,
)
from workers.explore.guards import refute_counterexample
from workers.explore.verification import Check, Verifier, WorldPool, verify_extension
from workers.planning.base import PlanningTask, PlanResult, PlanStatus
from workers.world import World
from workers.worlds import open_scene

GOAL = GoalRecord((pos("inside", "container1", "cube1"),))
#: what works: uncover container1 first
GOOD = (
    ("open-lid", "lid1", "container1"),
    ("place", "lid1"),
    ("grasp", "cube1"),
    ("drop-in-1", "cube1", "container1"),
)
#: what the model allows as well, and fails: container1 is still closed
BAD = (("grasp", "cube1"), ("drop-in-1", "cube1", "container1"))


class Fixed:
    """A planner that answers `plan` while the model allows it (preconditions hold), else
    what `fallback` plans."""

    def __init__(self, name: str, plan: tuple[tuple[str, ...], ...], fallback: object) -> None:
        self.name = name
        self.plan = plan
        self.fallback = fallback
        self.calls = 0

    def solve(self, task: PlanningTask, timeout_s: float = 10.0) -> PlanResult:
        self.calls += 1
        state = task.init
        for step in self.plan:
            if not task.domain.has_action(step[0]):
                break
            ground = task.domain.action(step[0]).ground(step[1:])
            if not ground.applicable(state):
                break
            state = ground.apply(state)
        else:
            if all(g.holds_in(state) for g in task.goal):
                return PlanResult(PlanStatus.SOLVED, self.plan)
        return self.fallback.solve(task, timeout_s)  # type: ignore[attr-defined]

    def close(self) -> None:
        pass


class Nothing:
    name = "nothing"

    def solve(self, task: PlanningTask, timeout_s: float = 10.0) -> PlanResult:
        return PlanResult(PlanStatus.UNSOLVABLE)


@pytest.fixture
def pantry() -> Iterator[tuple[World, KnowledgeBase]]:
    world, kb = open_scene("pantry")
    yield world, kb
    world.close()


def _candidate(kb: KnowledgeBase) -> KnowledgeBase:
    """`kb` plus a learned put-in that claims the item ends inside, with a precondition too
    weak: it says nothing of the lid."""
    action = Action(
        "drop-in-1",
        (Param("?i", "item"), Param("?c", "container")),
        (pos("holding", "?i"),),
        (pos("inside", "?c", "?i"), pos("hand-empty"), neg("holding", "?i")),
    )
    steps = (MetaStep("put-in", (("?i", "?i"), ("?c", "?c"))),)
    return replace(kb, domain=kb.domain.with_meta_action(MetaAction(action, steps)))


def _verifier(world: World, checker: object) -> Verifier:
    own = Fixed("own", GOOD, Nothing())
    verifier = Verifier(WorldPool(), own, checkers=(checker,))  # type: ignore[arg-type]
    verifier.pool.register("", world, world.save(), None)
    return verifier


def test_a_counterexample_fails_the_check_and_names_its_planner(pantry) -> None:  # type: ignore[no-untyped-def]
    world, kb = pantry
    candidate = _candidate(kb)
    check = _verifier(world, Fixed("other", BAD, Nothing())).check(candidate, GOAL)
    assert not check.ok and check.planner == "other"
    assert check.plan == BAD and check.failed_at == 1
    assert "other's plan" in check.message
    # the robot's own plan alone works
    alone = _verifier(world, Fixed("other", BAD, Nothing())).check(candidate, GOAL, own_only=True)
    assert alone.ok and alone.plans_checked == 1


def test_a_candidate_is_guarded_from_its_counterexample_then_kept(pantry) -> None:  # type: ignore[no-untyped-def]
    world, kb = pantry
    candidate = _candidate(kb)
    verifier = _verifier(world, Fixed("other", BAD, Fixed("again", GOOD, Nothing())))
    seen: list[Check] = []

    def refute(kb_: KnowledgeBase, check: Check) -> KnowledgeBase | None:
        seen.append(check)
        mine = verifier.plan(kb_, GOAL)
        assert mine is not None
        out = refute_counterexample(kb_, kb, [mine], (check.plan, check.init), check.failed_at or 0)
        return out[0] if out is not None else None

    decision = verify_extension(verifier, kb, [candidate], GOAL, [], refute=refute)
    assert len(seen) == 1 and seen[0].planner == "other"
    assert decision.kb is not None and decision.repaired
    guarded = decision.kb.domain.action("drop-in-1")
    assert neg("closed", "?c") in guarded.preconditions, guarded.preconditions
    # the counterexample is no longer a plan of the model; what is kept reaches the goal
    assert decision.checks[0].ok and decision.checks[0].plans_checked == 1


def test_without_a_repair_the_candidate_is_rejected(pantry) -> None:  # type: ignore[no-untyped-def]
    world, kb = pantry
    verifier = _verifier(world, Fixed("other", BAD, Nothing()))
    decision = verify_extension(verifier, kb, [_candidate(kb)], GOAL, [])
    assert decision.kb is None
    assert decision.first_failure is not None and decision.first_failure.planner == "other"


def test_a_new_action_no_verified_plan_uses_is_left_out(pantry) -> None:  # type: ignore[no-untyped-def]
    _world, kb = pantry
    candidate = _candidate(kb)
    out = refute_counterexample(candidate, kb, [], (BAD, frozenset()), 1)
    assert out is not None and out[1] == ["dropped drop-in-1"]
    assert not out[0].domain.has_action("drop-in-1")
    # an action the base already had is never dropped: with nothing to tell apart, no repair
    assert refute_counterexample(candidate, candidate, [], (BAD, frozenset()), 1) is None
