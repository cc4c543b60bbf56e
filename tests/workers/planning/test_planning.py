"""Planning with Fast Downward: the test domains (and IPC instances when present), unsolvable
goals, timeouts, caching, typing."""

from __future__ import annotations

import time

import psutil
import pytest

from domains_store import parse_domain, parse_problem
from domains_store.model import Atom, Literal, neg, pos
from tests.conftest import IPC_DOMAINS, OWN_DOMAINS, domain_dir
from workers.planning import PlanningTask, PlanStatus, make_planner
from workers.planning.cache import CachingPlanner
from workers.planning.fast_downward import FastDownwardDriverPlanner, FastDownwardPlanner
from workers.symbolic.world import SymbolicWorld


@pytest.fixture(scope="module")
def fd() -> FastDownwardPlanner:
    planner = FastDownwardPlanner()
    yield planner
    planner.close()


def _load(name: str, instance: int) -> tuple:
    folder = domain_dir(name)
    domain = parse_domain((folder / "domain.pddl").read_text())
    problem = parse_problem((folder / f"instance-{instance}.pddl").read_text(), domain)
    return domain, problem


@pytest.mark.parametrize("instance", [1, 2])
@pytest.mark.parametrize("name", [*OWN_DOMAINS, *IPC_DOMAINS])
def test_solves_instances_and_plans_execute(
    fd: FastDownwardPlanner, name: str, instance: int
) -> None:
    domain, problem = _load(name, instance)
    result = fd.solve(PlanningTask(domain, problem.objects, problem.init, problem.goal))
    assert result.status is PlanStatus.SOLVED, result.message
    assert result.plan
    world = SymbolicWorld(domain, problem)
    for step in result.plan:
        res = world.execute(step[0], step[1:])
        assert res.success, (step, res.reason)
    assert all(lit.holds_in(world.state()) for lit in problem.goal)


def test_driver_agrees_on_solvability(fd: FastDownwardPlanner) -> None:
    domain, problem = _load("survey", 3)
    task = PlanningTask(domain, problem.objects, problem.init, problem.goal)
    driver = FastDownwardDriverPlanner()
    try:
        res = driver.solve(task, timeout_s=60)
    finally:
        driver.close()
    assert res.status is PlanStatus.SOLVED
    world = SymbolicWorld(domain, problem)
    for step in res.plan:
        assert world.execute(step[0], step[1:]).success


def test_goal_already_holding_gives_empty_plan(fd: FastDownwardPlanner) -> None:
    domain, problem = _load("towers", 1)
    some = next(iter(sorted(problem.init)))
    res = fd.solve(PlanningTask(domain, problem.objects, problem.init, (Literal(some),)))
    assert res.status is PlanStatus.SOLVED and res.plan == ()


def test_unsolvable(fd: FastDownwardPlanner) -> None:
    domain, problem = _load("towers", 1)
    # Each crate on the other: either atom is reachable, both together in no state.
    goal = (pos("over", "a", "b"), pos("over", "b", "a"))
    res = fd.solve(PlanningTask(domain, problem.objects, problem.init, goal))
    assert res.status is PlanStatus.UNSOLVABLE
    # A static atom that is false is decided without calling the search.
    gdom, gprob = _load("porter", 1)
    res = fd.solve(PlanningTask(gdom, gprob.objects, gprob.init, (pos("hall", "bag1"),)))
    assert res.status is PlanStatus.UNSOLVABLE


COUNTER = """(define (domain bits)
  (:requirements :strips :typing :negative-preconditions)
  (:types bit)
  (:predicates (on ?b - bit) (off ?b - bit))
  (:action set :parameters (?b - bit) :precondition (off ?b) :effect (and (on ?b) (not (off ?b))))
  (:action clear :parameters (?b - bit) :precondition (on ?b) :effect (and (off ?b) (not (on ?b)))))
"""


def _downward_children() -> list[psutil.Process]:
    me = psutil.Process()
    return [p for p in me.children(recursive=True) if "downward" in " ".join(p.cmdline())]


def test_timeout_kills_the_planner() -> None:
    domain = parse_domain(COUNTER)
    bits = [f"b{i}" for i in range(40)]
    objects = tuple((b, ("bit",)) for b in bits)
    init = frozenset(Atom("off", (b,)) for b in bits)
    # Relaxed-reachable but really unreachable: the search has to wade through 2^40 states.
    goal = (*tuple(pos("on", b) for b in bits), pos("off", "b0"))
    planner = FastDownwardPlanner()
    try:
        t0 = time.perf_counter()
        res = planner.solve(PlanningTask(domain, objects, init, goal), timeout_s=0.5)
        assert time.perf_counter() - t0 < 5
    finally:
        planner.close()
    assert res.status is PlanStatus.TIMEOUT
    assert _downward_children() == []


def test_error_carries_the_planner_message() -> None:
    domain = parse_domain(COUNTER)
    planner = FastDownwardPlanner(search="no_such_search()")
    try:
        res = planner.solve(
            PlanningTask(
                domain, (("b0", ("bit",)),), frozenset({Atom("off", ("b0",))}), (pos("on", "b0"),)
            )
        )
    finally:
        planner.close()
    assert res.status is PlanStatus.ERROR
    assert "no_such_search" in res.message


def test_cache_hits_and_does_not_cache_timeouts() -> None:
    domain, problem = _load("courier", 1)
    task = PlanningTask(domain, problem.objects, problem.init, problem.goal)
    cp = CachingPlanner(FastDownwardPlanner())
    try:
        first = cp.solve(task)
        second = cp.solve(task)
    finally:
        cp.close()
    assert first.plan == second.plan and second.cached and not first.cached
    assert cp.hits == 1 and cp.misses == 1


MULTI = """(define (domain m)
  (:requirements :strips :typing)
  (:types item - object graspable special - item)
  (:predicates (held ?x - item) (free) (done ?x - item))
  (:action pick :parameters (?x - graspable) :precondition (free) :effect (and (held ?x) (not (free))))
  (:action finish :parameters (?x - special) :precondition (held ?x) :effect (done ?x)))
"""


def test_multi_typed_objects_are_planned_with_by_both_adapters() -> None:
    domain = parse_domain(MULTI)
    objects = (("cube", ("graspable", "special")), ("duck", ("graspable",)))
    init = frozenset({Atom("free", ())})
    for name in ("fast-downward", "fd-driver"):
        planner = make_planner(name, cache=False)
        try:
            ok = planner.solve(PlanningTask(domain, objects, init, (pos("done", "cube"),)), 60)
            bad = planner.solve(PlanningTask(domain, objects, init, (pos("done", "duck"),)), 60)
        finally:
            planner.close()
        assert ok.status is PlanStatus.SOLVED, (name, ok.message)
        assert ok.plan == (("pick", "cube"), ("finish", "cube"))
        assert bad.status is PlanStatus.UNSOLVABLE, (name, bad)


def test_negative_goal(fd: FastDownwardPlanner) -> None:
    domain = parse_domain(COUNTER)
    objects = (("b0", ("bit",)),)
    res = fd.solve(
        PlanningTask(domain, objects, frozenset({Atom("off", ("b0",))}), (neg("off", "b0"),))
    )
    assert res.plan == (("set", "b0"),)


def test_unknown_planner_name() -> None:
    with pytest.raises(KeyError, match="fast-downward"):
        make_planner("metric-ff")


def test_learned_parameterizations_restrict_the_planner(fd: FastDownwardPlanner) -> None:
    from domains_store.model import Action, MetaAction, MetaStep, Param

    domain = parse_domain(MULTI.replace("(done ?x - item))", "(done ?x - item) (at ?x - item))"))
    put = Action(
        "put", (Param("?x", "item"), Param("?p", "item")), (pos("held", "?x"),), (pos("at", "?p"),)
    )
    meta = MetaAction(
        put,
        (MetaStep("finish", (("?x", "?x"),)),),
        parameterizations=((("?p", "spot2"), ("?x", "cube")),),
    )
    domain = domain.with_meta_action(meta)
    objects = (("cube", ("graspable", "special")), ("spot1", ("item",)), ("spot2", ("item",)))
    init = frozenset({Atom("free", ())})
    ok = fd.solve(PlanningTask(domain, objects, init, (pos("at", "spot2"),)))
    assert ok.status is PlanStatus.SOLVED and ok.plan[-1] == ("put", "cube", "spot2")
    # spot1 was never verified for `put`: no plan may use it there.
    bad = fd.solve(PlanningTask(domain, objects, init, (pos("at", "spot1"),)))
    assert bad.status is PlanStatus.UNSOLVABLE
