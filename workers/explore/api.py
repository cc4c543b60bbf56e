"""The whole loop for one goal: plan, execute, explore if needed, extend, re-plan.

This is what the CLI, the benchmark and the service's jobs call.
"""

from __future__ import annotations

import logging
import random
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import Any

from domains_store.model import KnowledgeBase, Literal
from workers.execution import execute_step
from workers.explore.config import ExplorerConfig, preset
from workers.explore.context import Cancelled, ExplorationContext
from workers.explore.explorer import (
    ExplorationResult,
    Explorer,
    KeyAction,
    goal_entities,
)
from workers.explore.mcts import run_mcts
from workers.explore.observation import observe_state
from workers.explore.sampling import relevant_objects
from workers.planning.base import Planner, PlanningTask
from workers.planning.registry import make_planner
from workers.world import World

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class Demonstration:
    """Key skills with some of their parameters, e.g. `place obj=lid1; place obj=cube1`.

    Parameter names are the skill's PDDL parameter names without the `?`."""

    skills: tuple[str, ...]
    parameters: tuple[dict[str, str], ...] = ()

    def key_actions(self) -> tuple[KeyAction, ...]:
        params = self.parameters or tuple({} for _ in self.skills)
        if len(params) != len(self.skills):
            raise ValueError("a demonstration needs one parameter set per skill")
        return tuple(
            KeyAction(skill, tuple(sorted((f"?{k.lstrip('?')}", v) for k, v in p.items())))
            for skill, p in zip(self.skills, params, strict=True)
        )

    @staticmethod
    def parse(text: str) -> Demonstration:
        """`"place obj=lid1; place obj=cube1"` -> a demonstration (ValueError if malformed)."""
        skills: list[str] = []
        params: list[dict[str, str]] = []
        for part in text.split(";"):
            words = part.split()
            if not words:
                continue
            skills.append(words[0].lower())
            p: dict[str, str] = {}
            for w in words[1:]:
                if "=" not in w:
                    raise ValueError(f"expected name=value in the demonstration, got {w!r}")
                k, v = w.split("=", 1)
                p[k.lower().lstrip("?")] = v.lower()
            params.append(p)
        if not skills:
            raise ValueError("empty demonstration")
        return Demonstration(tuple(skills), tuple(params))

    def check(self, kb: KnowledgeBase) -> None:
        """Raise ValueError naming an unknown skill, parameter or object."""
        objects = dict(kb.all_objects())
        h = kb.domain.hierarchy
        for skill, p in zip(self.skills, self.parameters or [{}] * len(self.skills), strict=True):
            if not kb.domain.has_action(skill) or kb.domain.meta_action(skill) is not None:
                raise ValueError(f"unknown skill {skill!r}")
            action = kb.domain.action(skill)
            names = {prm.name[1:]: prm for prm in action.parameters}
            for k, v in p.items():
                if k not in names:
                    raise ValueError(f"skill {skill} has no parameter {k!r} (has {sorted(names)})")
                if v not in objects:
                    raise ValueError(f"unknown object {v!r} for {skill} {k}")
                if not any(h.known(t) and h.is_subtype(t, names[k].type) for t in objects[v]):
                    raise ValueError(f"{v} is not a {names[k].type} ({skill} {k})")


@dataclass(frozen=True)
class GoalRequest:
    """A goal and how to explore for it."""

    goal: tuple[Literal, ...]
    method: str = "OFL"
    budget_s: float = 900.0
    seed: int = 0
    demonstration: Demonstration | None = None
    l_max: int = 4
    config: ExplorerConfig | None = None


@dataclass
class GoalOutcome:
    """What happened to a goal."""

    #: solved_by_planning | extended | reached_by_search (MCTS) | budget_exhausted | failed |
    #: cancelled
    status: str
    kb: KnowledgeBase
    plan: list[tuple[str, ...]] = field(default_factory=list)
    new_actions: list[str] = field(default_factory=list)
    changed_actions: list[str] = field(default_factory=list)
    solved_by_planning_after: bool = False
    metrics: dict[str, float | int] = field(default_factory=dict)
    message: str = ""
    sequence: list[str] = field(default_factory=list)

    @property
    def success(self) -> bool:
        return self.status in ("solved_by_planning", "extended", "reached_by_search")

    def to_json(self) -> dict[str, object]:
        return {
            "status": self.status,
            "success": self.success,
            "plan": [list(s) for s in self.plan],
            "new_actions": self.new_actions,
            "changed_actions": self.changed_actions,
            "solved_by_planning_after": self.solved_by_planning_after,
            "metrics": self.metrics,
            "message": self.message,
            "sequence": self.sequence,
        }


def _config(request: GoalRequest, world: World, kb: KnowledgeBase) -> ExplorerConfig:
    """The request's configuration, or its method's preset with the scene's allow-list of
    predicates for precondition discovery."""
    if request.config is not None:
        return request.config
    cfg = preset(
        request.method,
        l_max=request.l_max,
        budget_s=request.budget_s,
        physics_free=world.name == "pddl",
    )
    allow = tuple(getattr(world, "discovery_predicates", ()) or ())
    info = _scene_info(kb)
    if info is not None:
        allow = allow or tuple(info.discovery_predicates)
    return replace(cfg, discovery_predicates=allow, volatile_predicates=volatile_predicates(kb))


def _scene_info(kb: KnowledgeBase) -> Any:
    """The catalog entry of `kb`'s scene, or None if it has none or the catalog lacks it."""
    if not kb.scene:
        return None
    from scenarios.catalog import UnknownScene, get_scene

    try:
        return get_scene(kb.scene)
    except UnknownScene:
        return None


def volatile_predicates(kb: KnowledgeBase) -> tuple[str, ...]:
    """Predicates of `kb`'s scene that a plan must not take from observation (`in-reach`:
    navigating adds it for the target but cannot delete it for everything else)."""
    info = _scene_info(kb)
    return tuple(info.volatile_predicates) if info is not None else ()


def plan_and_execute(
    kb: KnowledgeBase,
    world: World,
    goal: tuple[Literal, ...],
    planner: Planner,
    initial_state: int,
    timeout_s: float = 30.0,
    max_replans: int = 3,
) -> tuple[str, list[tuple[str, ...]], str]:
    """Plan from the observed initial state and execute with verification. Before a step whose
    precondition on a volatile predicate (the scene's `in-reach`, which the domain cannot keep
    up to date as the robot moves) is false in the world, the rest is planned again from the
    state observed then, at most `max_replans` times.

    Returns (outcome, the steps executed or planned, message), outcome one of: reached,
    no_plan, failed_execution."""
    world.restore(initial_state)
    ctx = ExplorationContext(kb, world, planner, goal, random.Random(0), initial_state, 1e9)
    objects = relevant_objects(ctx, kb, goal_entities(goal), 1.0)
    volatile = volatile_predicates(kb)
    # Without the volatile atoms: a plan that trusted `in-reach` of the start would grasp there
    # after walking away.
    init = observe_state(world, kb, objects, volatile)
    result = planner.solve(PlanningTask.from_kb(kb, init, goal), timeout_s)
    if not result.solved:
        return "no_plan", [], result.message or result.status.value
    world.restore(initial_state)
    done: list[tuple[str, ...]] = []
    todo = [tuple(s) for s in result.plan]
    replans = 0
    while todo:
        step = todo[0]
        ground = kb.domain.action(step[0]).ground(tuple(step[1:]))
        stale = [
            lit
            for lit in ground.preconditions
            if lit.atom.predicate in volatile and world.holds(lit.atom) != lit.positive
        ]
        if stale and replans < max_replans:
            replans += 1
            now = observe_state(world, kb, objects, volatile)
            again = planner.solve(PlanningTask.from_kb(kb, now, goal), timeout_s)
            if not again.solved:
                return (
                    "failed_execution",
                    done,
                    f"no plan from step {len(done)}: {stale[0]} is false",
                )
            todo = [tuple(s) for s in again.plan]
            continue
        rep = execute_step(world, kb, step, index=len(done))
        if not rep.success:
            return (
                "failed_execution",
                done + todo,
                f"step {len(done)} {' '.join(step)} failed: {rep.reason}",
            )
        done.append(step)
        todo.pop(0)
    if all(world.holds(g.atom) == g.positive for g in goal):
        return "reached", done, ""
    return "failed_execution", done, "plan executed but the goal does not hold"


def _plannable(
    kb: KnowledgeBase, world: World, goal: tuple[Literal, ...], planner: Planner, initial: int
) -> bool:
    world.restore(initial)
    ctx = ExplorationContext(kb, world, planner, goal, random.Random(0), initial, 1e9)
    init = observe_state(world, kb, relevant_objects(ctx, kb, goal_entities(goal), 1.0))
    return planner.solve(PlanningTask.from_kb(kb, init, goal), 30.0).solved


def _explore(
    kb: KnowledgeBase,
    world: World,
    planner: Planner,
    goal: tuple[Literal, ...],
    cfg: ExplorerConfig,
    request: GoalRequest,
    initial: int,
    failed_plan: list[tuple[str, ...]],
    metrics: dict[str, float | int],
    on_event: Callable[[dict[str, object]], None] | None,
    should_stop: Callable[[], bool] | None,
) -> ExplorationResult:
    """One exploration for `goal`; its counters are added to `metrics`."""
    ctx = ExplorationContext(
        kb,
        world,
        planner,
        goal,
        random.Random(request.seed),
        initial,
        cfg.budget_s,
        cfg.planner_timeout_s,
        on_event,
        should_stop,
        closed_loop=cfg.closed_loop,
        volatile_predicates=cfg.volatile_predicates,
    )
    demo = (
        request.demonstration.key_actions()
        if request.demonstration is not None and cfg.use_demonstration
        else ()
    )
    explorer = Explorer(ctx, cfg, demonstration=demo, failed_plan=failed_plan)
    try:
        return explorer.run()
    finally:
        assert ctx.exec_cache is not None
        add = {
            "iterations": explorer.iterations,
            "planner_calls": ctx.counters["planner_calls"],
            "executed_steps": ctx.counters["executed_steps"],
            "exec_cache_hits": ctx.exec_cache.hits,
            "exec_cache_steps_saved": ctx.exec_cache.steps_saved,
            "explore_time_s": ctx.clock.elapsed(),
            **{f"t_{k}": v for k, v in ctx.clock.timers.items()},
        }
        for k, v in add.items():
            metrics[k] = round(metrics.get(k, 0) + v, 4)
        ctx.exec_cache.clear()


def _search_mcts(
    kb: KnowledgeBase,
    world: World,
    request: GoalRequest,
    initial: int,
    case: str,
    metrics: dict[str, float | int],
    on_event: Callable[[dict[str, object]], None] | None,
    should_stop: Callable[[], bool] | None,
) -> GoalOutcome:
    """The MCTS baseline for a goal planning did not reach, from the initial state, with
    depth 4 * l_max (16 or 24 as in the paper). It never extends `kb`."""
    world.restore(initial)
    res = run_mcts(
        kb,
        world,
        request.goal,
        budget_s=request.budget_s,
        seed=request.seed,
        max_depth=4 * request.l_max,
        on_event=on_event,
        should_stop=should_stop,
    )
    metrics.update({k: v for k, v in res.metrics.items() if k != "time_s"})
    metrics.update(case=1 if case == "C1" else 2, search_time_s=round(res.time_s, 4))
    sequence = [str(s) for s in res.sequence]
    if res.success:
        metrics["time_to_success_s"] = round(res.time_s, 4)
        msg = f"case {case}: MCTS reached the goal in {len(sequence)} steps"
        return GoalOutcome("reached_by_search", kb, message=msg, sequence=sequence)
    msg = f"case {case}: MCTS did not reach the goal ({res.stop_reason}, {res.time_s:.0f} s)"
    return GoalOutcome("budget_exhausted", kb, message=msg)


def run_goal(
    kb: KnowledgeBase,
    world: World,
    request: GoalRequest,
    *,
    planner: Planner | None = None,
    on_event: Callable[[dict[str, object]], None] | None = None,
    should_stop: Callable[[], bool] | None = None,
) -> GoalOutcome:
    """Reach `request.goal`: by planning with `kb` if that works, otherwise by exploring; on
    success the extended KB is re-planned and executed to check the goal is now reached by
    planning alone. The world ends in its initial state."""
    t0 = time.perf_counter()
    sim0 = float(getattr(world, "sim_time_s", 0.0))
    own_planner = planner is None
    planner = planner or make_planner()
    initial = world.save()
    metrics: dict[str, float | int] = {}

    def emit(kind: str, **data: object) -> None:
        if on_event is not None:
            on_event({"event": kind, "t": round(time.perf_counter() - t0, 3), **data})

    def finish(outcome: GoalOutcome) -> GoalOutcome:
        world.restore(initial)
        outcome.metrics.update(metrics)
        outcome.metrics["time_s"] = round(time.perf_counter() - t0, 4)
        outcome.metrics["sim_time_s"] = round(float(getattr(world, "sim_time_s", 0.0)) - sim0, 4)
        emit("finished", status=outcome.status, new_actions=outcome.new_actions)
        if own_planner:
            planner.close()
        return outcome

    try:
        if request.demonstration is not None:
            request.demonstration.check(kb)
        emit("planning")
        status, plan, msg = plan_and_execute(kb, world, request.goal, planner, initial)
        if status == "reached":
            return finish(
                GoalOutcome("solved_by_planning", kb, plan, message="reached by planning")
            )
        case = "C1" if status == "no_plan" else "C2"
        emit("exploring", case=case, reason=msg)
        if request.method.upper() == "MCTS":
            return finish(
                _search_mcts(kb, world, request, initial, case, metrics, on_event, should_stop)
            )
        cfg = _config(request, world, kb)
        t_explore = time.perf_counter()
        # Several goal literals: explore for each one no plan reaches, one at a time, so
        # each learned action is small and later ones can generalize from earlier ones.
        subgoals: list[tuple[Literal, ...]] = [request.goal]
        if case == "C1" and len(request.goal) > 1:
            subgoals = [
                (lit,)
                for lit in request.goal
                if not _plannable(kb, world, (lit,), planner, initial)
            ] or [request.goal]
        current = kb
        new_actions: list[str] = []
        changed: list[str] = []
        sequence: list[str] = []
        phases: list[str] = []
        for n, sub in enumerate(subgoals):
            if n and _plannable(current, world, sub, planner, initial):
                continue
            left = cfg.budget_s - (time.perf_counter() - t_explore)
            if left <= 0:
                break
            share = left / (len(subgoals) - n)
            result = _explore(
                current,
                world,
                planner,
                sub,
                replace(cfg, budget_s=share),
                request,
                initial,
                plan if case == "C2" else [],
                metrics,
                on_event,
                should_stop,
            )
            if not result.success:
                metrics["case"] = 1 if case == "C1" else 2
                return finish(
                    GoalOutcome(
                        "budget_exhausted",
                        kb,
                        message=f"case {case}: no sequence found for {' '.join(map(str, sub))} "
                        f"within {cfg.budget_s:.0f} s",
                    )
                )
            current = result.kb
            new_actions.extend(result.new_actions)
            changed.extend(a for a in result.changed_actions if a not in changed)
            sequence.extend(str(s) for s in result.sequence)
            phases.append(result.phase)
            emit(
                "extended",
                phase=result.phase,
                goal=[str(g) for g in sub],
                new_actions=list(result.new_actions),
                changed_actions=list(result.changed_actions),
            )
        metrics["case"] = 1 if case == "C1" else 2
        metrics["time_to_success_s"] = round(time.perf_counter() - t_explore, 4)
        after, plan_after, msg_after = plan_and_execute(
            current, world, request.goal, planner, initial
        )
        return finish(
            GoalOutcome(
                "extended",
                current,
                plan_after,
                new_actions,
                changed,
                after == "reached",
                message=f"case {case}, found in phase {', '.join(phases)}"
                + ("" if after == "reached" else f"; re-planning: {msg_after}"),
                sequence=sequence,
            )
        )
    except Cancelled:
        return finish(GoalOutcome("cancelled", kb, message="cancelled"))
