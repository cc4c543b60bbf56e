"""Exploration on the project's own test domains (tests/pddl), physics-free: completion,
extension, generalization, case C2, open and closed loop, demonstrations, determinism.

The same behaviours are tested on IPC domains in test_explore_symbolic.py when those are
present; these need nothing but the repository."""

from __future__ import annotations

import os
import random
from dataclasses import replace

import pytest

from domains_store import Atom, parse_literals
from domains_store.model import pos
from scenarios.vocabulary import DEFAULT_VOCABULARY
from tests.workers.explore.helpers import (
    damaged,
    last_json_line_per_hashseed,
    remove_precondition,
)
from workers.explore.api import Demonstration, GoalRequest, run_goal
from workers.explore.completion import (
    Scope,
    apply_step,
    complete_and_run,
    complete_sequence,
    ground_preconditions,
)
from workers.explore.config import ExplorerConfig, preset
from workers.explore.context import ExplorationContext
from workers.explore.observation import observe_state
from workers.explore.step import Step
from workers.planning import make_planner
from workers.symbolic.world import SymbolicWorld

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__)))))
#: the goal of each survey instance that the damaged `report` (no `reported` effect) misses
SURVEY_GOALS = {1: "(reported s2)", 2: "(reported s3)", 3: "(reported s4)"}


@pytest.fixture(scope="module")
def planner():  # type: ignore[no-untyped-def]
    p = make_planner()
    yield p
    p.close()


def _survey(instance: int = 1):  # type: ignore[no-untyped-def]
    """A survey instance whose robot does not know that reporting makes a site reported."""
    return damaged("survey", instance, "report", "reported", SURVEY_GOALS[instance])


def _ctx(world, kb, goal, planner, seed: int = 0) -> ExplorationContext:  # type: ignore[no-untyped-def]
    cfg = ExplorerConfig(budget_s=60.0, vocabulary=DEFAULT_VOCABULARY)
    return ExplorationContext(kb, world, planner, goal, random.Random(seed), world.save(), cfg)


def test_completion_fills_the_key_actions_preconditions(planner) -> None:  # type: ignore[no-untyped-def]
    world, kb, goal, _, _ = _survey(1)
    ctx = _ctx(world, kb, goal, planner)
    init = observe_state(world, kb, ())
    key = Step("report", ("probe1", "s2", "s1"))
    comp = complete_sequence(ctx, kb, [key], Scope(init, ()))
    assert comp is not None and comp.main == (key,) and comp.keys == (0,)
    assert [s.action for s in comp.pre].count("dig") == 1
    state = init
    for s in comp.pre:
        state = apply_step(kb, state, s)
    assert all(lit.holds_in(state) for lit in ground_preconditions(kb, key))
    got = complete_and_run(ctx, kb, [key], Scope(init, ()))
    assert got is not None and got[1].reached
    # No soil at s3: no plan gives the probe a sample of it.
    assert (
        complete_sequence(ctx, kb, [Step("report", ("probe1", "s3", "s1"))], Scope(init, ()))
        is None
    )


@pytest.mark.parametrize("instance", [1, 2, 3])
def test_damaged_survey_is_repaired_with_a_typed_meta_action(planner, instance: int) -> None:  # type: ignore[no-untyped-def]
    world, kb, goal, _, _ = _survey(instance)
    out = run_goal(
        kb, world, GoalRequest(goal, budget_s=60, seed=instance, l_max=2), planner=planner
    )
    assert out.status == "learned" and out.solved_by_planning_after, out.message
    (name,) = out.new_actions
    assert name == "report-reported-1"
    meta = out.kb.domain.meta_action(name)
    assert meta is not None and [s.action for s in meta.steps] == ["report"]
    site = SURVEY_GOALS[instance][len("(reported ") : -1]
    assert pos("reported", f"?{site}") in meta.action.effects
    probe = next(p for p in meta.action.parameters if p.name.startswith("?probe"))
    assert out.kb.domain.hierarchy.is_subtype(probe.type, "probe") and probe.type != "probe"
    assert probe.type in out.kb.object_types[probe.name[1:]]
    assert any(step[0] == name for step in out.plan)
    again = run_goal(out.kb, world, GoalRequest(goal, budget_s=10), planner=planner)
    assert again.status == "solved_by_planning"


def test_generalization_reuses_the_learned_action_on_an_untyped_domain(planner) -> None:  # type: ignore[no-untyped-def]
    world, kb, _, _, _ = damaged("porter", 1, "put", "bag-in", "(bag-in bag1 west)")
    first = run_goal(
        kb,
        world,
        GoalRequest(tuple(parse_literals("(bag-in bag1 west)")), budget_s=30, l_max=2),
        planner=planner,
    )
    assert first.status == "learned"
    learned = first.new_actions[0]
    second = run_goal(
        first.kb,
        world,
        GoalRequest(tuple(parse_literals("(bag-in bag2 west)")), budget_s=30, l_max=2),
        planner=planner,
    )
    assert second.status == "learned" and second.solved_by_planning_after
    assert second.new_actions == [] and second.changed_actions == [learned]
    assert "generalize" in second.message
    bag_type = next(p.type for p in first.kb.domain.action(learned).parameters if p.name == "?bag1")
    assert bag_type in second.kb.object_types["bag2"]


def test_multi_atom_goal_with_negative_preconditions(planner) -> None:  # type: ignore[no-untyped-def]
    world, kb, goal, _, _ = damaged(
        "towers", 1, "stack", "over", "(over d c) (over c b) (over b a)"
    )
    out = run_goal(kb, world, GoalRequest(goal, budget_s=60, l_max=2), planner=planner)
    assert out.status == "learned" and out.solved_by_planning_after, out.message
    assert out.new_actions == ["stack-over-1"]


def test_demonstration_narrows_the_search(planner) -> None:  # type: ignore[no-untyped-def]
    world, kb, goal, _, _ = _survey(3)
    demo = Demonstration.parse("report p=probe1 s=s4")
    events: list[dict] = []
    out = run_goal(
        kb,
        world,
        GoalRequest(goal, method="OD", budget_s=60, seed=0, l_max=2, demonstration=demo),
        planner=planner,
        on_event=events.append,
    )
    plain = run_goal(
        kb, world, GoalRequest(goal, method="OFL", budget_s=60, seed=0, l_max=2), planner=planner
    )
    assert out.status == "learned" and "demonstration" in out.message
    assert next(e["phase"] for e in events if e["type"] == "phase_started") == "demonstration"
    assert out.metrics["iterations"] <= plain.metrics["iterations"]
    with pytest.raises(ValueError, match="unknown skill"):
        Demonstration.parse("fly p=probe1").check(kb)
    with pytest.raises(ValueError, match="no parameter"):
        Demonstration.parse("report zz=probe1").check(kb)


def test_case_c2_adds_the_missing_precondition(planner) -> None:  # type: ignore[no-untyped-def]
    _, kb0, goal, truth, problem = _survey(1)
    # The bin is full, and the robot's model does not know digging needs an empty bin.
    init = (problem.init - {Atom("bin-empty", ("bin1",))}) | {Atom("bin-full", ("bin1",))}
    problem = replace(problem, init=frozenset(init))
    world = SymbolicWorld(truth, problem)
    kb = replace(kb0, domain=remove_precondition(truth, "dig", "bin-empty"))
    out = run_goal(kb, world, GoalRequest(goal, budget_s=60, seed=0, l_max=2), planner=planner)
    assert out.status == "learned", out.message
    assert "C2" in out.message and "prepend" in out.message
    assert "dig" in out.changed_actions
    assert pos("bin-empty", "?b") in out.kb.domain.action("dig").preconditions
    assert out.solved_by_planning_after
    assert any(step[0] == "empty-bin" for step in out.plan)


def test_open_loop_cannot_plan_with_an_unmodelled_effect(planner) -> None:  # type: ignore[no-untyped-def]
    world, kb, goal, _, _ = _survey(1)
    cfg = replace(
        preset("OFL", l_max=2, budget_s=60, physics_free=True, vocabulary=DEFAULT_VOCABULARY),
        closed_loop=False,
    )
    out = run_goal(kb, world, GoalRequest(goal, budget_s=60, config=cfg), planner=planner)
    assert out.status == "learned" and out.solved_by_planning_after
    # The van leaves box1 at port2, which the damaged unload does not predict; the plane's
    # fill needs it there: only the closed loop, which observes it, can plan that fill.
    world2, kb2, goal2, _, _ = damaged(
        "courier", 1, "unload", "parcel-at", "(parcel-at box1 field1)"
    )
    ctx = _ctx(world2, kb2, goal2, planner)
    init = observe_state(world2, kb2, ())
    keys = [Step("unload", ("box1", "van2", "port2")), Step("unload", ("box1", "jet", "field1"))]
    assert complete_sequence(ctx, kb2, keys, Scope(init, ())) is None
    got = complete_and_run(ctx, kb2, keys, Scope(init, ()))
    assert got is not None and got[1].reached


SCRIPT = """
import json, sys
sys.path.insert(0, {repo!r})
from tests.workers.explore.helpers import damaged
from workers.explore.api import GoalRequest, run_goal
from domains_store import content_hash
w, kb, goal, _, _ = damaged("towers", 1, "stack", "over", "(over d c) (over c b) (over b a)")
out = run_goal(kb, w, GoalRequest(goal, budget_s=60, seed=3, l_max=3))
print(json.dumps({{"status": out.status, "sequence": out.sequence, "iterations": out.metrics["iterations"],
                  "plan": out.plan, "hash": content_hash(out.kb)}}))
"""


def test_same_seed_same_result_in_fresh_processes() -> None:
    outs = last_json_line_per_hashseed(SCRIPT.format(repo=REPO), ("1", "12345"), timeout=300)
    assert outs[0] == outs[1]
    assert outs[0]["status"] == "learned"
