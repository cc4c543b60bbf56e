"""`metaskill bench soundness`: is the learned domain a sound model for every planner?

For each scenario the knowledge is learned (the method, seed and budget given; with the
scenario's prior, as the evaluation grid does) or read from `--kb`; exported as a user would
(`metaskill export`: the domain and the problem observed in the scenario's initial state,
written to files and read back); planned by every planner named; and each plan executed in
the simulation from the initial state with the learned knowledge (meta-actions expand into
their skills). A plan that does not reach the goal is a counterexample to the model.
"""

from __future__ import annotations

import json
import logging
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from domains_store.model import KnowledgeBase, Literal
from domains_store.outcomes import JobOutcome

log = logging.getLogger(__name__)

#: besides every `metaskill planners` entry: none (the driver's lama-first is `fd-driver`,
#: its seq-opt-lmcut `fd-driver-opt`)
DEFAULT_METHOD = "OFL"


@dataclass(frozen=True)
class Tried:
    """One planner's plan for one scenario and how it ran."""

    scenario: str
    planner: str
    status: str  # executed | no_plan
    ok: bool
    steps: int
    message: str
    time_s: float

    def to_json(self) -> dict[str, Any]:
        return {
            "scenario": self.scenario,
            "planner": self.planner,
            "status": self.status,
            "ok": self.ok,
            "steps": self.steps,
            "message": self.message,
            "plan_s": round(self.time_s, 3),
        }


def learn(
    scenario_id: str,
    out: Path,
    method: str,
    seed: int,
    budget_s: float,
    clock: str,
) -> KnowledgeBase | None:
    """The knowledge after `method` learned scenario `scenario_id` from its prior (None if it
    was not learned within the budget)."""
    from domains_store.pddl_parse import parse_literals
    from domains_store.serialize import loads
    from workers.bench.explore import make_prior, prior_of, scenario_run
    from workers.explore.api import GoalRequest, run_goal
    from workers.worlds import open_scene

    sc = scenario_run(scenario_id)
    world, scene_kb = open_scene(sc.scene, sc.variant, seed, pictures=False)
    try:
        kb = scene_kb
        prior = prior_of(scenario_id)
        if prior:
            kb = loads(make_prior(out, prior, max(budget_s, 120.0)).read_text())
        request = GoalRequest(
            tuple(parse_literals(sc.goal)),
            method=method,
            budget_s=budget_s,
            seed=seed,
            demonstration=sc.demonstration,
            l_max=sc.l_max,
            variant=sc.variant or "",
            clock=clock,
        )
        outcome = run_goal(kb, world, request, scene_kb=scene_kb)
    finally:
        world.close()
    if outcome.status not in (JobOutcome.LEARNED, JobOutcome.SOLVED_BY_PLANNING):
        log.warning("%s: %s (%s)", scenario_id, outcome.status, outcome.message)
        return None
    return outcome.kb


def export_task(kb: KnowledgeBase, scenario_id: str, folder: Path) -> tuple[Path, Path]:
    """Write `kb` with scenario `scenario_id`'s observed initial state and goal as the files
    `metaskill export` writes (`domain.pddl`, `problem.pddl` in `folder`)."""
    from domains_store.pddl_parse import parse_literals
    from workers.bench.explore import scenario_run
    from workers.explore.observation import observe_state
    from workers.explore.scene_info import volatile_predicates
    from workers.planning.base import PlanningTask
    from workers.planning.compile import planner_pddl
    from workers.worlds import open_scene

    sc = scenario_run(scenario_id)
    world, scene_kb = open_scene(sc.scene, sc.variant, pictures=False)
    try:
        work = kb.on_scene_objects(scene_kb) if sc.variant else kb
        names = [o for o, _ in work.all_objects()]
        init = observe_state(world, work, names, volatile_predicates(work))
    finally:
        world.close()
    goal = tuple(parse_literals(sc.goal))
    domain_text, problem_text = planner_pddl(PlanningTask.from_kb(work, init, goal))
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "domain.pddl").write_text(domain_text)
    (folder / "problem.pddl").write_text(problem_text)
    return folder / "domain.pddl", folder / "problem.pddl"


def try_planners(
    kb: KnowledgeBase,
    scenario_id: str,
    domain_file: Path,
    problem_file: Path,
    planners: Sequence[str],
    timeout_s: float,
    on_try: Callable[[Tried], None] | None = None,
) -> list[Tried]:
    """Plan the exported task with each of `planners` (read back from the files) and execute
    each plan from the scenario's initial state with `kb`."""
    from domains_store.pddl_parse import parse_domain, parse_problem
    from workers.bench.explore import scenario_run
    from workers.explore.verification import execute_from
    from workers.planning.base import PlanningTask
    from workers.planning.registry import make_planner
    from workers.worlds import open_scene

    sc = scenario_run(scenario_id)
    domain = parse_domain(domain_file.read_text())
    task = PlanningTask.from_problem(domain, parse_problem(problem_file.read_text(), domain))
    goal: tuple[Literal, ...] = task.goal
    world, scene_kb = open_scene(sc.scene, sc.variant, pictures=False)
    out: list[Tried] = []
    try:
        work = kb.on_scene_objects(scene_kb) if sc.variant else kb
        for p in work.positions:
            add = getattr(world, "add_position", None)
            if add is not None:
                add(p)
        initial = world.save()
        for name in planners:
            planner = make_planner(name, cache=False)
            try:
                t0 = time.perf_counter()
                result = planner.solve(task, timeout_s)
                dt = time.perf_counter() - t0
            finally:
                planner.close()
            if not result.solved:
                row = Tried(
                    scenario_id, name, "no_plan", False, 0, result.message or result.status, dt
                )
            else:
                plan = tuple(tuple(s) for s in result.plan)
                run = execute_from(work, world, goal, plan, initial)
                row = Tried(scenario_id, name, "executed", run.reached, len(plan), run.message, dt)
            out.append(row)
            if on_try is not None:
                on_try(row)
    finally:
        world.close()
    return out


def run_soundness(
    scenarios: Sequence[str],
    planners: Sequence[str],
    out: Path,
    *,
    kb_file: Path | None = None,
    method: str = DEFAULT_METHOD,
    seed: int = 0,
    budget_s: float = 120.0,
    clock: str = "work",
    timeout_s: float = 60.0,
    on_try: Callable[[Tried], None] | None = None,
) -> dict[str, Any]:
    """Learn (or load), export, plan with each planner and execute, per scenario; the report:
    per scenario and planner tried/ok, the failures, every row. Files go under `out`."""
    from domains_store.serialize import loads

    out.mkdir(parents=True, exist_ok=True)
    rows: list[Tried] = []
    learned: dict[str, bool] = {}
    for sc in scenarios:
        t0 = time.perf_counter()
        if kb_file is not None:
            kb: KnowledgeBase | None = loads(kb_file.read_text())
        else:
            kb = learn(sc, out, method, seed, budget_s, clock)
        learned[sc] = kb is not None
        if kb is None:
            continue
        (out / sc).mkdir(parents=True, exist_ok=True)
        from domains_store.serialize import dumps

        (out / sc / "knowledge.json").write_text(dumps(kb))
        domain_file, problem_file = export_task(kb, sc, out / sc)
        log.info("%s: learned/loaded in %.1f s", sc, time.perf_counter() - t0)
        rows += try_planners(kb, sc, domain_file, problem_file, planners, timeout_s, on_try)
    summary: dict[str, dict[str, dict[str, int]]] = {}
    for r in rows:
        cell = summary.setdefault(r.scenario, {}).setdefault(r.planner, {"tried": 0, "ok": 0})
        cell["tried"] += int(r.status == "executed")
        cell["ok"] += int(r.ok)
    report = {
        "scenarios": list(scenarios),
        "planners": list(planners),
        "learned": learned,
        "plans": sum(r.status == "executed" for r in rows),
        "executed_ok": sum(r.ok for r in rows),
        "failures": [r.to_json() for r in rows if r.status == "executed" and not r.ok],
        "no_plan": [r.to_json() for r in rows if r.status == "no_plan"],
        "by_scenario": summary,
        "rows": [r.to_json() for r in rows],
        "method": method,
        "seed": seed,
        "budget_s": budget_s,
        "clock": clock,
    }
    (out / "report.json").write_text(json.dumps(report, indent=2))
    return report
