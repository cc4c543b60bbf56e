"""Planning the classical fragment: costs, either types, constants; grounding by reachability;
the portfolio; the plan validator."""

from __future__ import annotations

import time
from pathlib import Path

import pytest

from domains_store import parse_domain, parse_problem
from domains_store.model import Atom, pos
from workers.planning import PlanningTask, PlanStatus, make_planner
from workers.planning.fast_downward import FastDownwardPlanner
from workers.planning.grounding import GroundingTimeout, clear_cache, ground, split_static
from workers.planning.search import Outcome, short_plan
from workers.planning.validate import validate_plan

DATA = Path(__file__).resolve().parents[2] / "data" / "pddl"

EITHER_DOMAIN = """(define (domain checks)
  (:requirements :strips :typing)
  (:types van bike parcel)
  (:predicates (seen ?m - (either van parcel)) (ready))
  (:action inspect :parameters (?m - (either van parcel)) :precondition (ready)
    :effect (seen ?m)))"""


def _load(folder: str, problem: str):
    domain = parse_domain((DATA / folder / "domain.pddl").read_text())
    return domain, parse_problem((DATA / folder / f"{problem}.pddl").read_text(), domain)


@pytest.fixture(scope="module")
def portfolio():
    p = FastDownwardPlanner()
    yield p
    p.close()


@pytest.fixture(scope="module")
def fd_only():
    """Fast Downward's search alone, with the cost-aware configuration."""
    p = FastDownwardPlanner(configs=("lama-costs",))
    yield p
    p.close()


def test_cheapest_plan_under_the_cost_metric(portfolio, fd_only) -> None:
    domain, problem = _load("courier", "detour")
    task = PlanningTask.from_problem(domain, problem)
    assert task.uses_costs
    for planner in (portfolio, fd_only):
        result = planner.solve(task, 30)
        assert result.status is PlanStatus.SOLVED, result.message
        check = validate_plan(domain, problem, result.plan)
        assert check.valid, check.message
        # Round by mid (2 + 2) rather than the direct road (10): 4 steps costing 6, not 3 and 12.
        assert (check.length, check.cost) == (4, 6), result.plan


def test_without_a_metric_plans_are_short(portfolio) -> None:
    domain, problem = _load("courier", "detour-no-metric")
    task = PlanningTask.from_problem(domain, problem)
    assert not task.uses_costs
    result = portfolio.solve(task, 30)
    assert [s[0] for s in result.plan] == ["load", "drive", "unload"]
    assert validate_plan(domain, problem, result.plan).cost == 3  # one per step


def test_empty_parameter_lists_constants_and_free_actions(portfolio, fd_only) -> None:
    domain, problem = _load("courier", "hub")
    for planner in (portfolio, fd_only):
        result = planner.solve(PlanningTask.from_problem(domain, problem), 30)
        check = validate_plan(domain, problem, result.plan)
        assert check.valid, (result, check)
        assert ("open-gate",) in result.plan and ("seal", "parcel1") in result.plan
    # The cheapest way rides the free bike: load 1 + open 1 + unload 1 + seal 2.
    assert (
        validate_plan(
            domain, problem, portfolio.solve(PlanningTask.from_problem(domain, problem), 30).plan
        ).cost
        == 5
    )


def test_either_typed_parameters_range_over_the_members_only(portfolio) -> None:
    domain = parse_domain(EITHER_DOMAIN)
    objects = (("v1", ("van",)), ("b1", ("bike",)), ("p1", ("parcel",)))
    init = frozenset({Atom("ready")})
    ok = portfolio.solve(PlanningTask(domain, objects, init, (pos("seen", "v1"),)), 10)
    assert ok.plan == (("inspect", "v1"),)
    bad = portfolio.solve(PlanningTask(domain, objects, init, (pos("seen", "b1"),)), 10)
    assert bad.status is PlanStatus.UNSOLVABLE
    # The driver path compiles the union away (Fast Downward rejects `either` parameters).
    driver = make_planner("fd-driver", cache=False)
    try:
        res = driver.solve(PlanningTask(domain, objects, init, (pos("seen", "p1"),)), 60)
    finally:
        driver.close()
    assert res.plan == (("inspect", "p1"),), res.message


def test_untyped_constants_reach_the_grounder(portfolio) -> None:
    domain, problem = _load("lamps", "chain")
    assert "mains" not in dict(problem.objects)
    task = PlanningTask(domain, problem.objects, problem.init, problem.goal)
    assert ("mains", ("object",)) in task.objects  # added whatever the entry point
    result = portfolio.solve(task, 10)
    assert result.plan[0] == ("switch-on",) and len(result.plan) == 4
    assert validate_plan(domain, problem, result.plan).valid


def test_grounding_keeps_only_reachable_operators() -> None:
    domain, problem = _load("courier", "hub")
    static, fluent = split_static(domain, problem.init)
    objects = PlanningTask.from_problem(domain, problem).objects
    values = problem.function_values
    clear_cache()
    # Without the van anywhere, nothing can drive.
    no_van = ground(domain, objects, static, fluent - {Atom("at", ("van1", "west"))}, values)
    assert not any(op.name == "drive" for op in no_van.operators)
    gt = ground(domain, objects, static, fluent, values)
    assert gt is not no_van and gt.covers(no_van.reached)  # grounded again, covering both
    names = {(op.name, op.args) for op in gt.operators}
    # Roads are static: the van drives only along them, and never from a site to itself.
    assert ("drive", ("van1", "west", "east")) in names
    assert ("drive", ("van1", "east", "west")) not in names
    assert not any(op.name == "drive" and op.args[1] == op.args[2] for op in gt.operators)
    # Only vehicles are loaded, and the bike only where its lanes take it (never to west).
    assert ("load", ("parcel1", "bike1", "west")) in names
    assert all(op.args[1] in ("van1", "bike1") for op in gt.operators if op.name == "load")
    assert ("ride", ("bike1", "hub", "west")) not in names
    costs = {(op.name, op.args): op.cost for op in gt.operators}
    assert costs[("drive", ("van1", "east", "hub"))] == 3 and costs[("open-gate", ())] == 1
    assert costs[("ride", ("bike1", "west", "east"))] == 0  # no cost effect
    # A later call from a state within the reached atoms reuses the grounding.
    moved = (fluent - {Atom("at", ("van1", "west"))}) | {Atom("at", ("van1", "east"))}
    assert ground(domain, objects, static, moved, values) is gt


def test_grounding_past_its_deadline_is_a_timeout_not_unsolvable() -> None:
    domain, problem = _load("lamps", "chain")
    static, fluent = split_static(domain, problem.init)
    objects = (*((f"lamp{i}", ("object",)) for i in range(300)), ("mains", ("object",)))
    wires = frozenset(Atom("wired", (f"lamp{i}", f"lamp{j}")) for i in range(300) for j in (i + 1,))
    with pytest.raises(GroundingTimeout):
        ground(domain, objects, static | wires, fluent, deadline=time.perf_counter() - 1)
    planner = FastDownwardPlanner()
    try:
        task = PlanningTask(domain, objects, static | wires, (pos("powered", "lamp299"),))
        result = planner.solve(task, timeout_s=1e-6)
    finally:
        planner.close()
    assert result.status is PlanStatus.TIMEOUT


def test_short_plan_search_is_optimal_and_bounded() -> None:
    domain, problem = _load("lamps", "chain")
    task = PlanningTask.from_problem(domain, problem)
    static, fluent = split_static(domain, task.init)
    gt = ground(domain, task.objects, static, fluent)
    init = sum(1 << i for i, a in enumerate(gt.atoms) if a in task.init)
    goal = 1 << gt.index[Atom("powered", ("lamp3",))]
    found = short_plan(gt, init, goal, 0)
    assert found.outcome is Outcome.SOLVED
    assert [gt.operators[i].name for i in found.plan] == ["switch-on", "feed", "feed", "feed"]
    assert short_plan(gt, init, goal, 0, budget=1).outcome is Outcome.BUDGET
    # A goal no state meets (an atom both true and false): the whole space is searched.
    unreachable = 1 << gt.index[Atom("powered", ("lamp1",))]
    assert short_plan(gt, init, unreachable, unreachable).outcome is Outcome.UNSOLVABLE


def test_portfolio_chooses_by_size_and_metric(portfolio) -> None:
    domain, problem = _load("courier", "detour")
    task = PlanningTask.from_problem(domain, problem)
    static, fluent = split_static(domain, task.init)
    gt = ground(domain, task.objects, static, fluent, task.function_values)
    assert portfolio._portfolio(task, gt)[0] == "lama-costs"
    unit = PlanningTask(domain, task.objects, task.init, task.goal)
    assert portfolio._portfolio(unit, gt) == ("eager-ff", "lama-first")
    big = gt.__class__(gt.atoms, gt.operators * 1000, gt.static, gt.fluent_predicates)
    assert portfolio._portfolio(unit, big)[0] == "lama-first"


@pytest.mark.parametrize("name", ["fd-eager-ff", "fd-lama-first", "fd-lama-costs"])
def test_single_configurations_are_planners_by_name(name: str) -> None:
    domain, problem = _load("courier", "hub")
    planner = make_planner(name, cache=False)
    try:
        result = planner.solve(PlanningTask.from_problem(domain, problem), 30)
    finally:
        planner.close()
    assert result.solved, result.message
    assert validate_plan(domain, problem, result.plan).valid


def test_validator_names_the_failing_step() -> None:
    domain, problem = _load("courier", "detour")
    good = (("load", "parcel1", "van1", "west"), ("drive", "van1", "west", "east"))
    assert not validate_plan(domain, problem, good).valid  # the parcel is still in the van
    full = (*good, ("unload", "parcel1", "van1", "east"))
    verdict = validate_plan(domain, problem, full)
    assert verdict.valid and verdict.cost == 12 and verdict.length == 3
    wrong = (("drive", "van1", "mid", "east"),)
    assert "precondition (at van1 mid) is false" in validate_plan(domain, problem, wrong).message
    typed = (("drive", "parcel1", "west", "east"),)
    assert "parcel1 is not a van" in validate_plan(domain, problem, typed).message
    assert "unknown action" in validate_plan(domain, problem, (("fly", "van1"),)).message


@pytest.mark.parametrize(("folder", "problem"), [("courier", "hub"), ("lamps", "chain")])
def test_grounding_keeps_every_operator_the_translator_keeps(
    folder: str, problem: str, tmp_path: Path
) -> None:
    """Fast Downward's translator (run as its own process) prunes at least as much as we do:
    an operator it keeps and we dropped would be a reachable one lost."""
    import subprocess
    import sys

    from workers.planning.fast_downward import fast_downward_root

    domain, prob = _load(folder, problem)
    task = PlanningTask.from_problem(domain, prob)
    static, fluent = split_static(domain, task.init)
    gt = ground(domain, task.objects, static, fluent, task.function_values)
    ours = {" ".join((op.name, *op.args)) for op in gt.operators}
    driver = fast_downward_root() / "fast-downward.py"
    files = [str(DATA / folder / "domain.pddl"), str(DATA / folder / f"{problem}.pddl")]
    subprocess.run(
        [sys.executable, str(driver), "--translate", *files],
        cwd=tmp_path,
        capture_output=True,
        check=True,
    )
    lines = (tmp_path / "output.sas").read_text().splitlines()
    theirs = {lines[i + 1].strip() for i, line in enumerate(lines) if line == "begin_operator"}
    assert theirs and theirs <= ours


ONE_WAY = """(define (domain one-way)
  (:requirements :strips)
  (:predicates (have ?k) (done ?k))
  (:action use :parameters (?k) :precondition (have ?k)
    :effect (and (not (have ?k)) (done ?k))))"""


def test_an_incomplete_search_giving_up_is_not_a_proof_of_unsolvability() -> None:
    # Relaxed-reachable, really unsolvable: using the key uses it up.
    domain = parse_domain(ONE_WAY)
    task = PlanningTask(
        domain,
        (("k", ("object",)),),
        frozenset({Atom("have", ("k",))}),
        (pos("done", "k"), pos("have", "k")),
    )
    alone = FastDownwardPlanner(configs=("ehc(ff())",))  # enforced hill-climbing: incomplete
    then_complete = FastDownwardPlanner(configs=("ehc(ff())", "eager-ff"))
    try:
        gave_up = alone.solve(task, 30)
        proved = then_complete.solve(task, 30)
    finally:
        alone.close()
        then_complete.close()
    assert gave_up.status is PlanStatus.ERROR and "no proof" in gave_up.message
    assert proved.status is PlanStatus.UNSOLVABLE
