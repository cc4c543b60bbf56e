"""Exploration on the physics-free world: components alone, then end to end."""

from __future__ import annotations

import os
import random
from collections import Counter
from dataclasses import replace

import pytest

from domains_store import Atom, parse_literals
from domains_store.model import neg, pos
from scenarios.vocabulary import DEFAULT_VOCABULARY
from tests.conftest import needs_ipc
from tests.workers.explore.helpers import damaged, last_json_line_per_hashseed
from workers.explore.api import Demonstration, GoalRequest, run_goal
from workers.explore.completion import Reached, Scope, complete_and_run, complete_sequence
from workers.explore.config import ExplorerConfig
from workers.explore.context import ExplorationContext
from workers.explore.discovery import Candidate, filter_candidates
from workers.explore.explorer import Explorer
from workers.explore.observation import observe_state
from workers.explore.phase import Phase
from workers.explore.step import Step
from workers.planning import make_planner

ROVERS = "rovers-strips-automatic"


@pytest.fixture(scope="module")
def planner():
    p = make_planner()
    yield p
    p.close()


def _rover(instance: int = 1):
    goal = {1: "waypoint2", 2: "waypoint0", 3: "waypoint2"}[instance]
    return damaged(
        ROVERS,
        instance,
        "communicate_soil_data",
        "communicated_soil_data",
        f"(communicated_soil_data {goal})",
    )


def _ctx(world, kb, goal, planner, seed: int = 0) -> ExplorationContext:
    sid = world.save()
    cfg = ExplorerConfig(budget_s=60.0, vocabulary=DEFAULT_VOCABULARY)
    return ExplorationContext(kb, world, planner, goal, random.Random(seed), sid, cfg)


def _explorer(ctx: ExplorationContext, init, **config) -> Explorer:  # type: ignore[no-untyped-def]
    """An explorer on `ctx`'s resources with `config`, started from the observed `init`."""
    explorer = Explorer(
        replace(ctx, config=ExplorerConfig(**config, vocabulary=DEFAULT_VOCABULARY))
    )
    explorer.init = init
    return explorer


def test_completion_fills_the_key_actions_preconditions(planner) -> None:
    world, kb, goal, _, _ = _rover(1)
    ctx = _ctx(world, kb, goal, planner)
    init = observe_state(world, kb, ())
    key = Step(
        "communicate_soil_data", ("rover0", "general", "waypoint2", "waypoint2", "waypoint0")
    )
    comp = complete_sequence(ctx, kb, [key], Scope(init, ()))
    assert comp is not None
    assert comp.main == (key,) and comp.keys == (0,)
    actions = [s.action for s in comp.pre]
    assert "sample_soil" in actions and actions[-1] != "communicate_soil_data"
    # The fill makes every precondition of the key action true in the robot's model.
    from workers.explore.completion import apply_step, ground_preconditions

    state = init
    for s in comp.pre:
        state = apply_step(kb, state, s)
    assert all(lit.holds_in(state) for lit in ground_preconditions(kb, key))
    # Executed, the completed sequence reaches the goal the damaged model cannot plan for.
    got = complete_and_run(ctx, kb, [key], Scope(init, ()))
    assert got is not None and got[1].reached


def test_completion_fails_when_preconditions_cannot_be_planned(planner) -> None:
    world, kb, goal, _, _ = _rover(1)
    ctx = _ctx(world, kb, goal, planner)
    init = observe_state(world, kb, ())
    # waypoint1 has no soil sample: no plan gives the rover a soil analysis of it.
    key = Step(
        "communicate_soil_data", ("rover0", "general", "waypoint1", "waypoint2", "waypoint0")
    )
    assert complete_sequence(ctx, kb, [key], Scope(init, ())) is None


def test_discovery_filters() -> None:
    goal = (pos("inside", "box", "cube"),)
    raw = [
        Candidate(-1, neg("on", "box", "lid")),  # kept: a side effect before a later key action
        Candidate(0, pos("inside", "box", "cube")),  # (i) a goal atom
        Candidate(1, pos("on", "table", "lid")),  # toggled with the next one ...
        Candidate(2, neg("on", "table", "lid")),  # ... (iii) both go
        Candidate(2, pos("clear", "x")),  # kept
        Candidate(3, pos("clear", "x")),  # (ii) produced by the last action
        Candidate(2, neg("on", "box", "lid")),  # duplicate of the first
    ]
    kept = filter_candidates(raw, goal, last_index=3)
    assert kept == [Candidate(-1, neg("on", "box", "lid")), Candidate(2, pos("clear", "x"))]


def test_extension_builds_a_meta_action_with_subtypes(planner) -> None:
    world, kb, goal, _, _ = _rover(1)
    out = run_goal(
        kb, world, GoalRequest(goal, method="OFL", budget_s=60, seed=0, l_max=2), planner=planner
    )
    assert out.status == "learned" and out.solved_by_planning_after
    (name,) = out.new_actions
    assert name == "communicate_soil_data-communicated_soil_data-1"
    meta = out.kb.domain.meta_action(name)
    assert meta is not None
    assert [s.action for s in meta.steps] == ["communicate_soil_data"]
    assert pos("communicated_soil_data", "?waypoint2") in meta.action.effects
    types = {p.name: p.type for p in meta.action.parameters}
    assert types["?rover0"] == "rover-rover0-1"
    assert out.kb.domain.hierarchy.is_subtype("rover-rover0-1", "rover")
    assert "rover-rover0-1" in out.kb.object_types["rover0"]
    # The learned action is in the plan that now reaches the goal.
    assert any(step[0] == name for step in out.plan)
    # Asked again, the extended KB needs no exploration.
    again = run_goal(out.kb, world, GoalRequest(goal, budget_s=10), planner=planner)
    assert again.status == "solved_by_planning"


def test_generalization_reuses_a_learned_action(planner) -> None:
    world, kb, _, _, _ = damaged("gripper-round-1-strips", 1, "drop", "at", "(at ball1 roomb)")
    first = run_goal(
        kb,
        world,
        GoalRequest(tuple(parse_literals("(at ball1 roomb)")), budget_s=30, l_max=2),
        planner=planner,
    )
    assert first.status == "learned"
    learned = first.new_actions[0]
    second = run_goal(
        first.kb,
        world,
        GoalRequest(tuple(parse_literals("(at ball2 roomb)")), budget_s=30, l_max=2),
        planner=planner,
    )
    assert second.status == "learned" and second.solved_by_planning_after
    assert second.new_actions == [] and second.changed_actions == [learned]
    assert "generalize" in second.message
    ball_type = next(
        p.type for p in first.kb.domain.action(learned).parameters if p.name == "?ball1"
    )
    assert ball_type in second.kb.object_types["ball2"]


def test_multi_atom_goal_is_explored_atom_by_atom(planner) -> None:
    world, kb, goal, _, _ = damaged(
        "blocks-strips-typed", 1, "stack", "on", "(on d c) (on c b) (on b a)"
    )
    events: list[dict] = []
    out = run_goal(
        kb, world, GoalRequest(goal, budget_s=60, l_max=2), planner=planner, on_event=events.append
    )
    assert out.status == "learned" and out.solved_by_planning_after
    # the events and the message name every literal and what became of it
    (parts,) = [e for e in events if e["type"] == "parts"]
    assert [p["literal"] for p in parts["literals"]] == [str(g) for g in goal]
    explored = [e["goal"] for e in events if e["type"] == "extended"]
    assert explored and all(len(g) == 1 for g in explored), "one literal at a time"
    for lit in goal:
        assert f"{lit} learned" in out.message or f"{lit} planned" in out.message, out.message


def test_a_goal_of_two_learnable_literals_is_learned_part_by_part() -> None:
    """Pantry: each literal alone is learnable; together they are explored one after the other
    and the whole is verified by planning."""
    from workers.worlds import open_scene

    world, kb = open_scene("pantry")
    goal = tuple(parse_literals("(inside container1 cube1) (inside container2 duck)"))
    events: list[dict] = []
    try:
        out = run_goal(kb, world, GoalRequest(goal, budget_s=60), on_event=events.append)
    finally:
        world.close()
    assert out.status == "learned", out.message
    (parts,) = [e for e in events if e["type"] == "parts"]
    assert {p["literal"]: p["reached_by_planning"] for p in parts["literals"]} == {
        "(inside container1 cube1)": False,
        "(inside container2 duck)": False,
    }
    assert "parts: (inside container1 cube1) learned, (inside container2 duck) " in out.message
    assert [g.goal_text for g in out.kb.goals] == [
        "(inside container1 cube1) (inside container2 duck)"
    ]


def test_demonstration_narrows_the_search(planner) -> None:
    world, kb, goal, _, _ = _rover(1)
    demo = Demonstration.parse("communicate_soil_data r=rover0 p=waypoint2")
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
    started = [e["phase"] for e in events if e["type"] == "phase_started"]
    assert started[0] == "demonstration"
    assert out.metrics["iterations"] <= plain.metrics["iterations"]
    with pytest.raises(ValueError, match="unknown skill"):
        Demonstration.parse("fly r=rover0").check(kb)
    with pytest.raises(ValueError, match="no parameter"):
        Demonstration.parse("communicate_soil_data zz=rover0").check(kb)


@pytest.mark.parametrize("instance", [1, 2, 3])
def test_damaged_rover_is_repaired(planner, instance: int) -> None:
    world, kb, goal, _, _ = _rover(instance)
    out = run_goal(
        kb, world, GoalRequest(goal, budget_s=60, seed=instance, l_max=2), planner=planner
    )
    assert out.status == "learned", out.message
    assert out.solved_by_planning_after
    assert out.metrics["time_to_success_s"] < 60


SCRIPT = """
import json, sys
sys.path.insert(0, {repo!r})
from tests.workers.explore.helpers import damaged
from workers.explore.api import GoalRequest, run_goal
from domains_store import content_hash
w, kb, goal, _, _ = damaged("blocks-strips-typed", 1, "stack", "on", "(on d c) (on c b) (on b a)")
out = run_goal(kb, w, GoalRequest(goal, budget_s=60, seed=3, l_max=3))
print(json.dumps({{"status": out.status, "sequence": out.sequence, "iterations": out.metrics["iterations"],
                  "plan": out.plan, "hash": content_hash(out.kb)}}))
"""


@needs_ipc  # the script reads an IPC domain in a fresh process
def test_same_seed_same_result_in_fresh_processes() -> None:
    repo = os.path.dirname(
        os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    )
    outs = last_json_line_per_hashseed(SCRIPT.format(repo=repo), ("1", "12345"), timeout=300)
    assert outs[0] == outs[1]
    assert outs[0]["status"] == "learned"


def test_case_c2_adds_the_missing_precondition(planner) -> None:
    from dataclasses import replace

    from tests.workers.explore.helpers import remove_precondition
    from workers.symbolic.world import SymbolicWorld

    _, kb0, goal, truth, problem = _rover(1)
    # The store is full, and the robot's model does not know sampling needs an empty store.
    init = (problem.init - {Atom("empty", ("rover0store",))}) | {Atom("full", ("rover0store",))}
    problem = replace(problem, init=frozenset(init))
    world = SymbolicWorld(truth, problem)
    kb = replace(kb0, domain=remove_precondition(truth, "sample_soil", "empty"))
    out = run_goal(kb, world, GoalRequest(goal, budget_s=60, seed=0, l_max=2), planner=planner)
    assert out.status == "learned", out.message
    assert "C2" in out.message and "prepend" in out.message
    assert "sample_soil" in out.changed_actions
    assert pos("empty", "?s") in out.kb.domain.action("sample_soil").preconditions
    assert out.solved_by_planning_after
    assert any(step[0] == "drop" for step in out.plan)


def test_open_loop_completion_is_the_papers_algorithm_2(planner) -> None:
    from dataclasses import replace

    from workers.explore.config import preset

    world, kb, goal, _, _ = _rover(1)
    cfg = replace(
        preset("OFL", l_max=2, budget_s=60, physics_free=True, vocabulary=DEFAULT_VOCABULARY),
        closed_loop=False,
    )
    out = run_goal(kb, world, GoalRequest(goal, budget_s=60, config=cfg), planner=planner)
    assert out.status == "learned" and out.solved_by_planning_after
    # Open loop plans every fill from the model's prediction: on the damaged logistics task
    # the second key action's fill needs the unmodelled effect of the first, which only the
    # closed loop can observe.
    world2, kb2, goal2, _, _ = damaged(
        "logistics-strips-typed", 1, "unload-truck", "at", "(at obj23 pos1)"
    )
    ctx = _ctx(world2, kb2, goal2, planner)
    init = observe_state(world2, kb2, ())
    keys = [
        Step("unload-truck", ("obj23", "tru2", "apt2")),
        Step("unload-truck", ("obj23", "tru1", "pos1")),
    ]
    assert complete_sequence(ctx, kb2, keys, Scope(init, ())) is None
    got = complete_and_run(ctx, kb2, keys, Scope(init, ()))
    assert got is not None and got[1].reached


def _gripper_pick_and_move(planner):  # type: ignore[no-untyped-def]
    """Gripper with a damaged drop, after running the key actions pick ball1, move to roomb,
    every object observed: (ctx, kb, init, keys, the key boundaries reached, observed)."""
    world, kb, goal, _, _ = damaged("gripper-round-1-strips", 1, "drop", "at", "(at ball1 roomb)")
    ctx = _ctx(world, kb, goal, planner)
    observed = tuple(sorted(o for o, _ in kb.all_objects()))
    init = observe_state(world, kb, ())
    keys = [Step("pick", ("ball1", "rooma", "left")), Step("move", ("rooma", "roomb"))]
    reached: list[Reached] = []
    assert complete_and_run(ctx, kb, keys, Scope(init, (), observed), reached=reached) is not None
    return ctx, kb, init, keys, reached, observed


def test_a_sample_may_start_with_the_keys_that_reached_a_new_state(planner) -> None:
    ctx, kb, init, keys, reached, observed = _gripper_pick_and_move(planner)
    pick = keys[0]
    # closed loop observed the state after the first key action before planning the second,
    # and the state the whole sequence reached
    assert [k for k, _ in reached] == [(pick,), tuple(keys)]
    explorer = _explorer(ctx, init, prefix_reuse=1.0, l_max=2)
    store: dict[frozenset[Atom], tuple[Step, ...]] = {}
    start = explorer._signature(init, observed)
    explorer._note_prefixes(store, start, reached, observed)
    assert list(store.values()) == [(pick,), tuple(keys)] and not reached
    # the start itself is no prefix worth keeping
    reached.append(((), init))
    explorer._note_prefixes(store, start, reached, observed)
    assert len(store) == 2
    relevant = tuple(sorted(o for o, _ in kb.all_objects()))
    phase = Phase("test", 0.0, kb, relevant, "c1")
    steps = explorer._sample_keys(phase, 2, store)
    # without given key actions the two drawn ones follow the prefix
    assert steps is not None and len(steps) in (3, 4) and steps[0] == pick
    never = _explorer(ctx, init, prefix_reuse=0.0, l_max=2)
    firsts = {
        never._sample_keys(phase, 2, store)[0]  # type: ignore[index]
        for _ in range(20)
    }
    assert len(firsts) > 1, "without reuse every key action is drawn"


def test_a_prefix_that_led_nowhere_is_drawn_less_often(planner) -> None:
    ctx, kb, init, _, reached, observed = _gripper_pick_and_move(planner)
    explorer = _explorer(ctx, init, prefix_reuse=1.0, l_max=2)
    store: dict[frozenset[Atom], tuple[Step, ...]] = {}
    explorer._note_prefixes(store, explorer._signature(init, observed), reached, observed)
    (picked, moved) = list(store)
    relevant = tuple(sorted(o for o, _ in kb.all_objects()))
    phase = Phase("test", 0.0, kb, relevant, "c1")

    def starts() -> Counter[frozenset[Atom]]:
        out: Counter[frozenset[Atom]] = Counter()
        for _ in range(200):
            assert explorer._sample_keys(phase, 1, store) is not None
            assert explorer.prefix_used is not None
            out[explorer.prefix_used] += 1
        return out

    even = starts()
    assert even[picked] > 60 and even[moved] > 60  # uniform while neither has led nowhere
    explorer.prefix_dead[moved] = 19  # weight 1/20
    skewed = starts()
    assert skewed[moved] < 30 < skewed[picked]
