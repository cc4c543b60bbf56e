"""The MCTS baseline on the project's own test domains (tests/pddl): search, the widening law in
the trace, saved states, budgets, cancellation, determinism. test_mcts.py has the same on IPC
domains when those are present."""

from __future__ import annotations

import os

import pytest

from domains_store import parse_literals
from scenarios.vocabulary import DEFAULT_VOCABULARY
from tests.workers.explore.helpers import damaged, last_json_line_per_hashseed
from tests.workers.explore.test_mcts import CountingWorld, _replay_reaches
from workers.explore.api import GoalRequest, run_goal
from workers.explore.context import Cancelled
from workers.explore.mcts import Visit, run_mcts, widening_expands

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__)))))


def _survey(instance: int = 3, goal: str = "(reported s4)"):  # type: ignore[no-untyped-def]
    """A survey instance whose robot does not know that reporting makes a site reported."""
    world, kb, literals, _, _ = damaged("survey", instance, "report", "reported", goal)
    return world, kb, literals


def test_mcts_reaches_the_damaged_survey_goal_following_the_widening_law() -> None:
    world, kb, goal = _survey()
    before = world.state()
    visits: list[Visit] = []
    res = run_mcts(
        kb, world, goal, budget_s=30, seed=7, trace=visits.append, vocabulary=DEFAULT_VOCABULARY
    )
    assert res.success, res.to_json()
    assert res.sequence[-1].action == "report"
    assert _replay_reaches(world, [s.pddl for s in res.sequence], goal)
    assert world.state() == before
    by_law = selected = 0
    for v in visits:
        forced = v.untried > 0 and (v.children == 0 or v.all_children_terminal)
        if v.untried == 0:
            assert not v.expanded
        elif forced:
            assert v.expanded
        else:
            assert v.expanded is widening_expands(v.n_visits, 0.6), v
            by_law += v.expanded
            selected += not v.expanded
    assert by_law > 0 and selected > 0
    assert sum(v.expanded for v in visits) == res.expansions


def test_mcts_reaches_an_untyped_goal() -> None:
    world, kb, goal, _, _ = damaged("porter", 1, "put", "bag-in", "(bag-in bag1 west)")
    res = run_mcts(kb, world, goal, budget_s=30, seed=1, vocabulary=DEFAULT_VOCABULARY)
    assert res.success and res.sequence[-1].action == "put"
    assert _replay_reaches(world, [s.pddl for s in res.sequence], goal)


def test_exhausted_tree_and_budget_free_every_saved_state() -> None:
    # s3 has no soil: the goal is unreachable; depth 2 exhausts the tree.
    inner, kb, goal = _survey(1, "(reported s3)")
    world = CountingWorld(inner)
    before = inner.state()
    res = run_mcts(kb, world, goal, budget_s=30, seed=0, max_depth=2, vocabulary=DEFAULT_VOCABULARY)
    assert not res.success and res.stop_reason == "exhausted"
    assert world.saves == world.frees and not world.live and inner.state() == before
    res = run_mcts(kb, world, goal, budget_s=1.0, seed=0, vocabulary=DEFAULT_VOCABULARY)
    assert not res.success and res.stop_reason == "budget" and res.time_s >= 1.0
    assert world.saves == world.frees and not world.live and inner.state() == before


def test_cancellation_frees_the_states_and_restores_the_world() -> None:
    inner, kb, goal = _survey(1, "(reported s3)")
    world = CountingWorld(inner)
    before = inner.state()
    calls = iter(range(10**6))
    with pytest.raises(Cancelled):
        run_mcts(
            kb,
            world,
            goal,
            budget_s=30,
            seed=0,
            should_stop=lambda: next(calls) >= 200,
            vocabulary=DEFAULT_VOCABULARY,
        )
    assert world.saves > 1 and world.saves == world.frees and inner.state() == before


def test_run_goal_with_mcts_plans_first_and_never_extends_the_kb() -> None:
    world, kb, goal = _survey()
    out = run_goal(kb, world, GoalRequest(goal, method="MCTS", budget_s=30, seed=0, l_max=4))
    assert out.status == "reached_by_search" and out.success, out.message
    assert out.kb == kb and out.new_actions == [] and out.changed_actions == []
    assert out.sequence and out.sequence[-1].startswith("(report")
    plannable = tuple(parse_literals("(sample-of probe1 s4)"))
    first = run_goal(kb, world, GoalRequest(plannable, method="MCTS", budget_s=5))
    assert first.status == "solved_by_planning" and "iterations" not in first.metrics


SCRIPT = """
import json, sys
sys.path.insert(0, {repo!r})
from tests.workers.explore.helpers import damaged
from scenarios.vocabulary import DEFAULT_VOCABULARY
from workers.explore.mcts import run_mcts
w, kb, goal, _, _ = damaged("survey", 3, "report", "reported", "(reported s4)")
r = run_mcts(kb, w, goal, budget_s=60, seed=7, vocabulary=DEFAULT_VOCABULARY).to_json()
print(json.dumps({{k: r[k] for k in ("success", "iterations", "expansions", "max_tree_depth",
                                     "sequence")}}))
"""


def test_same_seed_same_search_in_fresh_processes() -> None:
    outs = last_json_line_per_hashseed(SCRIPT.format(repo=REPO), ("1", "4242"), timeout=120)
    assert outs[0] == outs[1]
    assert outs[0]["success"] and outs[0]["expansions"] > 1
