"""The MCTS baseline on the physics-free world: the widening law, search, states, determinism."""

from __future__ import annotations

import math
import os
from collections.abc import Mapping, Sequence

import pytest

from domains_store import (
    Atom,
    KnowledgeBase,
    Literal,
    parse_domain,
    parse_literals,
    parse_problem,
)
from domains_store.model import HiddenValue
from scenarios.vocabulary import DEFAULT_VOCABULARY
from tests.conftest import needs_ipc
from tests.workers.explore.helpers import damaged, last_json_line_per_hashseed
from workers.explore.api import GoalRequest, run_goal
from workers.explore.context import Cancelled
from workers.explore.mcts import Visit, run_mcts, widening_expands
from workers.symbolic.world import SymbolicWorld
from workers.world import Arg, ContinuousParam, ExecResult

ROVERS = "rovers-strips-automatic"
REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__)))))


def _rover(
    goal: str = "(communicated_soil_data waypoint2)",
) -> tuple[SymbolicWorld, KnowledgeBase, tuple[Literal, ...]]:
    """Rover instance 1, whose robot does not know communicating soil data achieves it."""
    world, kb, literals, _, _ = damaged(
        ROVERS, 1, "communicate_soil_data", "communicated_soil_data", goal
    )
    return world, kb, literals


class CountingWorld:
    """A world that counts the states saved and freed through it."""

    def __init__(self, inner: SymbolicWorld) -> None:
        self.inner = inner
        self.name = inner.name
        self.live: set[int] = set()
        self.saves = 0
        self.frees = 0
        self.peak = 0  # the most states alive at once

    def save(self) -> int:
        sid = self.inner.save()
        self.saves += 1
        self.live.add(sid)
        self.peak = max(self.peak, len(self.live))
        return sid

    def restore(self, state_id: int) -> None:
        assert state_id in self.live, f"restore of a state not saved or freed: {state_id}"
        self.inner.restore(state_id)

    def free(self, state_id: int) -> None:
        assert state_id in self.live, f"free of a state not saved or already freed: {state_id}"
        self.frees += 1
        self.live.discard(state_id)
        self.inner.free(state_id)

    def execute(
        self, action: str, args: Sequence[Arg], continuous: Mapping[str, HiddenValue] | None = None
    ) -> ExecResult:
        return self.inner.execute(action, args, continuous)

    def holds(self, atom: Atom) -> bool:
        return self.inner.holds(atom)

    def state(self, atoms: Sequence[Atom] | None = None) -> frozenset[Atom]:
        return self.inner.state(atoms)

    def objects_near(self, entities: Sequence[str], radius: float) -> tuple[str, ...]:
        return self.inner.objects_near(entities, radius)

    def continuous_parameters(self, action: str) -> tuple[ContinuousParam, ...]:
        return self.inner.continuous_parameters(action)

    @property
    def sim_time_s(self) -> float:
        return self.inner.sim_time_s

    def close(self) -> None:
        self.inner.close()


def _exact_floor_pow(n: int, p: int, q: int) -> int:
    """floor(n ** (p/q)) by its definition: the largest k with k**q <= n**p."""
    k = 0
    while (k + 1) ** q <= n**p:
        k += 1
    return k


def _replay_reaches(
    world: SymbolicWorld, steps: Sequence[tuple[str, ...]], goal: Sequence[Literal]
) -> bool:
    """Run `steps` in a fresh copy of the ground-truth world; True if the goal then holds."""
    fresh = SymbolicWorld(world.truth, world.problem)
    for step in steps:
        assert fresh.execute(step[0], step[1:]).success, step
    return all(fresh.holds(g.atom) == g.positive for g in goal)


def test_widening_law_is_the_formula() -> None:
    for n in range(1, 51):
        expected = _exact_floor_pow(n, 3, 5) > _exact_floor_pow(n - 1, 3, 5)
        assert widening_expands(n, 0.6) is expected, n
        if n not in (32, 33):  # 32 ** 0.6 == 8 exactly; float pow says 7.999...
            assert expected == (math.floor(n**0.6) > math.floor((n - 1) ** 0.6)), n
    assert [n for n in range(1, 51) if widening_expands(n, 0.6)] == [
        1, 4, 7, 11, 15, 20, 26, 32, 39, 47
    ]  # fmt: skip
    assert [n for n in range(1, 40) if widening_expands(n, 0.5)] == [1, 4, 9, 16, 25, 36]
    assert all(widening_expands(n, 1.0) for n in range(1, 20))
    assert not any(widening_expands(n, 0.0) for n in range(1, 20))  # 0 ** 0 == 1
    with pytest.raises(ValueError):
        widening_expands(0, 0.6)


def test_mcts_reaches_the_damaged_rover_goal() -> None:
    world, kb, goal = _rover()
    before = world.state()
    res = run_mcts(kb, world, goal, budget_s=30, seed=0, vocabulary=DEFAULT_VOCABULARY)
    assert res.success, res.to_json()
    assert res.time_s < 30 and res.iterations >= 1 and res.expansions >= len(res.sequence)
    assert 1 <= res.max_tree_depth <= 16 and len(res.sequence) <= 16
    assert res.sequence[-1].action == "communicate_soil_data"
    assert _replay_reaches(world, [s.pddl for s in res.sequence], goal)
    assert world.state() == before  # the world is left where it was
    data = res.to_json()
    assert data["success"] is True and data["sequence"] == [str(s) for s in res.sequence]
    timers = res.metrics
    assert (
        timers["t_expand"] >= timers["t_execution"] > 0 and timers["expansions"] == res.expansions
    )
    inside = timers["t_execution"] + timers["t_observe"]
    assert timers["t_expand"] + timers["t_sample_feasible"] >= inside
    assert timers["t_check_expanding"] + timers["t_expand"] + timers["t_select_child"] <= res.time_s


def test_mcts_reaches_a_gripper_goal() -> None:
    world, kb, goal, _, _ = damaged("gripper-round-1-strips", 1, "drop", "at", "(at ball1 roomb)")
    res = run_mcts(kb, world, goal, budget_s=30, seed=1, vocabulary=DEFAULT_VOCABULARY)
    assert res.success
    assert [s.action for s in res.sequence][-1] == "drop"
    assert _replay_reaches(world, [s.pddl for s in res.sequence], goal)


def test_expansions_follow_the_widening_law() -> None:
    world, kb, goal = _rover()
    visits: list[Visit] = []
    res = run_mcts(
        kb, world, goal, budget_s=30, seed=0, trace=visits.append, vocabulary=DEFAULT_VOCABULARY
    )
    assert res.success
    by_law = 0
    selected = 0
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
    # The law decided both ways, at visit counts beyond the first.
    assert by_law > 0 and selected > 0
    assert sum(v.expanded for v in visits) == res.expansions


def test_saved_states_are_freed() -> None:
    inner, kb, goal = _rover()
    world = CountingWorld(inner)
    res = run_mcts(kb, world, goal, budget_s=30, seed=0, vocabulary=DEFAULT_VOCABULARY)
    assert res.success and world.saves > 1
    assert world.saves == world.frees and not world.live and not inner._saved


def test_terminal_nodes_free_their_states_during_the_search() -> None:
    # waypoint1 has no soil sample, so the goal is unreachable; depth 2 exhausts the tree.
    inner, kb, goal = _rover("(communicated_soil_data waypoint1)")
    world = CountingWorld(inner)
    before = inner.state()
    live_at_visit: list[tuple[Visit, int]] = []
    res = run_mcts(
        kb,
        world,
        goal,
        budget_s=30,
        seed=0,
        max_depth=2,
        trace=lambda v: live_at_visit.append((v, len(world.live))),
        vocabulary=DEFAULT_VOCABULARY,
    )
    assert not res.success and res.stop_reason == "exhausted" and res.time_s < 30
    last, live = live_at_visit[-1]
    # The root's last visit finds every child terminal: their states are gone, only its own is left.
    assert last.depth == 0 and last.all_children_terminal and not last.expanded
    assert live == 1
    assert world.saves == world.frees and not world.live and inner.state() == before


def test_the_tree_never_exceeds_its_node_cap_and_pruned_nodes_free_their_states() -> None:
    # The goal is unreachable, so the search fills the tree and goes on pruning.
    inner, kb, goal = _rover("(communicated_soil_data waypoint1)")
    world = CountingWorld(inner)
    before = inner.state()
    at_visit: list[tuple[int, int]] = []
    res = run_mcts(
        kb,
        world,
        goal,
        budget_s=3,
        seed=0,
        max_nodes=20,
        trace=lambda v: at_visit.append((len(world.live), world.frees)),
        vocabulary=DEFAULT_VOCABULARY,
    )
    pruned = res.metrics["pruned"]
    assert not res.success and pruned > 0 and res.metrics["nodes"] > 20 + pruned
    # Every node in the tree holds one saved state: at most 20 at any time, though the search
    # saved many more; each pruned node's state was freed during the search.
    assert world.peak == 20 and max(live for live, _ in at_visit) <= 20
    assert world.saves > 20 and at_visit[-1][1] >= pruned
    assert world.saves == world.frees and not world.live and inner.state() == before


def test_a_cap_the_tree_does_not_reach_changes_nothing() -> None:
    runs = []
    for cap in (10**6, 400):
        world, kb, goal = _rover()
        visits: list[Visit] = []
        res = run_mcts(
            kb,
            world,
            goal,
            budget_s=30,
            seed=0,
            max_nodes=cap,
            trace=visits.append,
            vocabulary=DEFAULT_VOCABULARY,
        )
        assert res.success and res.metrics["pruned"] == 0
        runs.append((visits, res.sequence, res.iterations, res.expansions, res.metrics["nodes"]))
    assert runs[0] == runs[1]


def test_a_small_cap_prunes_and_still_searches() -> None:
    world, kb, goal = _rover()
    res = run_mcts(
        kb, world, goal, budget_s=30, seed=0, max_nodes=17, vocabulary=DEFAULT_VOCABULARY
    )
    assert res.metrics["nodes"] > 17
    assert res.success == bool(res.sequence)
    if res.success:
        assert _replay_reaches(world, [s.pddl for s in res.sequence], goal)
    with pytest.raises(ValueError, match="max_nodes"):
        run_mcts(kb, world, goal, budget_s=1, seed=0, max_nodes=16, vocabulary=DEFAULT_VOCABULARY)


def test_budget_is_respected_and_the_world_restored() -> None:
    inner, kb, goal = _rover("(communicated_soil_data waypoint1)")
    world = CountingWorld(inner)
    before = inner.state()
    res = run_mcts(kb, world, goal, budget_s=1.5, seed=0, vocabulary=DEFAULT_VOCABULARY)
    assert not res.success and res.stop_reason == "budget"
    assert 1.5 <= res.time_s < 5
    assert world.saves == world.frees and inner.state() == before


SCRIPT = """
import json, sys
sys.path.insert(0, {repo!r})
from tests.workers.explore.helpers import damaged
from scenarios.vocabulary import DEFAULT_VOCABULARY
from workers.explore.mcts import run_mcts
w, kb, goal, _, _ = damaged("rovers-strips-automatic", 3, "communicate_soil_data",
                            "communicated_soil_data", "(communicated_soil_data waypoint2)")
r = run_mcts(kb, w, goal, budget_s=60, seed=7, vocabulary=DEFAULT_VOCABULARY).to_json()
print(json.dumps({{k: r[k] for k in ("success", "iterations", "expansions", "max_tree_depth",
                                     "sequence")}}))
"""


@needs_ipc  # the script reads an IPC domain in a fresh process
def test_same_seed_same_search_in_fresh_processes() -> None:
    outs = last_json_line_per_hashseed(SCRIPT.format(repo=REPO), ("1", "4242"), timeout=120)
    assert outs[0] == outs[1]
    assert outs[0]["success"] and outs[0]["expansions"] > 1


def test_run_goal_with_mcts_never_extends_the_kb() -> None:
    world, kb, goal = _rover()
    before = world.state()
    out = run_goal(kb, world, GoalRequest(goal, method="MCTS", budget_s=30, seed=0, l_max=4))
    assert out.status == "reached_by_search" and out.success, out.message
    assert out.kb == kb and out.new_actions == [] and out.changed_actions == []
    assert not out.kb.domain.meta_actions and out.kb.domain.actions == kb.domain.actions
    assert out.sequence and out.sequence[-1].startswith("(communicate_soil_data")
    assert out.metrics["time_to_success_s"] > 0 and out.metrics["iterations"] >= 1
    assert "sim_time_s" in out.metrics and out.metrics["max_tree_depth"] <= 16
    assert world.state() == before
    data = out.to_json()
    assert data["success"] is True and data["status"] == "reached_by_search"
    assert set(data) == {
        "status", "success", "reached", "learned", "plan", "new_actions", "changed_actions",
        "solved_by_planning_after", "checks", "phases", "metrics", "message", "sequence",
    }  # fmt: skip
    assert data["reached"] is True and data["learned"] is False


def test_run_goal_with_mcts_plans_first_and_reports_exhaustion() -> None:
    world, kb, _ = _rover()
    plannable = tuple(parse_literals("(have_soil_analysis rover0 waypoint2)"))
    first = run_goal(kb, world, GoalRequest(plannable, method="MCTS", budget_s=5))
    assert first.status == "solved_by_planning" and "iterations" not in first.metrics
    hopeless = tuple(parse_literals("(communicated_soil_data waypoint1)"))
    out = run_goal(kb, world, GoalRequest(hopeless, method="MCTS", budget_s=1.0, l_max=4))
    assert out.status == "not_learned" and not out.success
    assert out.kb == kb and out.metrics["iterations"] >= 1


def test_cancellation_frees_the_states_and_restores_the_world() -> None:
    inner, kb, goal = _rover("(communicated_soil_data waypoint1)")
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


NAV_TRUTH = """
(define (domain carry)
  (:requirements :strips :typing)
  (:types spot item)
  (:predicates (at ?p - spot) (in ?i - item ?p - spot) (holding ?i - item) (free) (done))
  (:action nav-in-reach
    :parameters (?current_pos - spot ?goal_pos - spot)
    :precondition (at ?current_pos)
    :effect (and (at ?goal_pos) (not (at ?current_pos))))
  (:action nav-at
    :parameters (?current_pos - spot ?goal_pos - spot)
    :precondition (at ?current_pos)
    :effect (and (at ?goal_pos) (not (at ?current_pos))))
  (:action pick
    :parameters (?i - item ?p - spot)
    :precondition (and (at ?p) (in ?i ?p) (free))
    :effect (and (holding ?i) (not (in ?i ?p)) (not (free))))
  (:action drop
    :parameters (?i - item ?p - spot)
    :precondition (and (at ?p) (holding ?i))
    :effect (and (free) (not (holding ?i)) (in ?i ?p))))
"""
NAV_PROBLEM = """
(define (problem carry-1) (:domain carry)
  (:objects s1 s2 s3 - spot box - item)
  (:init (at s1) (in box s1) (free))
  (:goal (in box s3)))
"""


def _carry() -> tuple[SymbolicWorld, KnowledgeBase]:
    truth = parse_domain(NAV_TRUTH)
    problem = parse_problem(NAV_PROBLEM, truth)
    return SymbolicWorld(truth, problem), KnowledgeBase(truth, problem.objects)


def _is_nav(step: object) -> bool:
    return getattr(step, "action", "").startswith("nav-")


def test_navigation_pruning_follows_the_authors_rules() -> None:
    world, kb = _carry()
    hopeless = tuple(parse_literals("(done)"))
    pruned: list[Visit] = []
    res = run_mcts(
        kb,
        world,
        hopeless,
        budget_s=30,
        seed=0,
        max_depth=4,
        trace=pruned.append,
        vocabulary=DEFAULT_VOCABULARY,
    )
    assert res.stop_reason == "exhausted"  # every option was tried
    full: list[Visit] = []
    res_full = run_mcts(
        kb,
        world,
        hopeless,
        budget_s=30,
        seed=0,
        max_depth=4,
        trace=full.append,
        nav_pruning=False,
        vocabulary=DEFAULT_VOCABULARY,
    )
    assert res_full.stop_reason == "exhausted" and res_full.expansions > res.expansions
    assert any(_is_nav(v.node_step) and _is_nav(v.expanded_step) for v in full)
    goals_per_node: dict[int, list[str]] = {}
    for v in pruned:
        step = v.expanded_step
        if step is None or not _is_nav(step):
            continue
        assert not _is_nav(v.node_step), "navigation right after navigation"
        assert step.args[0] != step.args[1], "navigation to where the robot is"
        assert step.action == "nav-in-reach", "nav-at kept where nav-in-reach covers the goal"
        goals_per_node.setdefault(v.node, []).append(step.args[1])
    for goals in goals_per_node.values():
        assert len(goals) == len(set(goals)), "two navigation options to one goal"
    assert goals_per_node
    # Pruned, the goal is still reached: pick, navigate, drop.
    found = run_mcts(
        kb,
        world,
        tuple(parse_literals("(in box s3)")),
        budget_s=30,
        seed=0,
        vocabulary=DEFAULT_VOCABULARY,
    )
    assert found.success and [s.action for s in found.sequence][-1] == "drop"
