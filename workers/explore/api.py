"""The whole loop for one goal: plan, execute, explore if needed, extend, verify.

This is what the CLI, the benchmarks and the service's jobs call. A goal ends in one of:

- `solved_by_planning`: the knowledge as it was plans a sequence that, executed, reaches it;
- `learned`: exploration reached it and an extension was *verified*: from the initial state,
  planning with the extended knowledge reaches the goal in execution (the paper's definition),
  and every goal the knowledge recorded before still does (nothing is forgotten);
- `not_learned`: the budget ran out, or nothing found could be verified;
- `reached_by_search` (the MCTS baseline, which never extends the knowledge) or `cancelled`.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable, Sequence

from domains_store.model import GoalRecord, KnowledgeBase
from domains_store.outcomes import JobOutcome
from workers.explore.context import Cancelled
from workers.explore.goal import SUCCESS, Demonstration, GoalOutcome, GoalRequest
from workers.explore.goal_run import GoalRun, keep_both
from workers.explore.guards import Use, guard_actions, uses
from workers.explore.methods import method_runner
from workers.explore.scene_info import scene_opener, scene_vocabulary, volatile_predicates
from workers.explore.verification import PlanRun, Verifier, WorldPool, plan_and_execute
from workers.planning.base import Planner
from workers.planning.registry import make_checkers, make_planner
from workers.world import World

__all__ = [
    "SUCCESS",
    "Demonstration",
    "GoalOutcome",
    "GoalRequest",
    "keep_both",
    "run_goal",
    "scene_opener",
    "scene_vocabulary",
    "volatile_predicates",
]

log = logging.getLogger(__name__)


def run_goal(
    kb: KnowledgeBase,
    world: World,
    request: GoalRequest,
    *,
    planner: Planner | None = None,
    on_event: Callable[[dict[str, object]], None] | None = None,
    should_stop: Callable[[], bool] | None = None,
    verifier: Verifier | None = None,
    protect: Sequence[GoalRecord] = (),
    initial_state: int | None = None,
    scene_kb: KnowledgeBase | None = None,
) -> GoalOutcome:
    """Reach `request.goal`: by planning with `kb` if that works, otherwise with the runner
    of `request.method` (an exploration variant explores and may extend the knowledge; a
    search baseline only searches). An extension is kept only if it is verified (see the
    module docstring) against this goal and against every goal `kb` records plus `protect`
    (re-checked in their variants' worlds, which `verifier` opens; by default one is made for
    `kb`'s scene). The outcome's knowledge records the goal when it was solved.

    `scene_kb` is the robot's initial knowledge of the world's variant: `kb` then acts on its
    objects, and what is learned is kept for all of `kb`'s objects. `initial_state` is the
    world's saved initial state (default: the state it is in now). The world ends in its
    initial state."""
    knowledge = kb
    if scene_kb is not None:
        kb = knowledge.on_scene_objects(scene_kb)
    t0 = time.perf_counter()
    sim0 = world.sim_time_s
    own_planner = planner is None
    planner = planner or make_planner()
    if initial_state is not None:
        world.restore(initial_state)
    initial = world.save() if initial_state is None else initial_state
    volatile = volatile_predicates(kb)
    own_verifier = verifier is None
    if verifier is None:
        checkers = make_checkers()
        verifier = Verifier(
            WorldPool(scene_opener(kb, request.seed)), planner, volatile, checkers=checkers
        )
    verifier.pool.register(request.variant, world, initial, scene_kb)
    record = GoalRecord(request.goal, request.variant)
    protected = list(kb.goals)
    for r in protect:
        if r.key not in {p.key for p in protected}:
            protected.append(r)
    protected = [r for r in protected if r.key != record.key]
    metrics: dict[str, float | int] = {}
    phase_log: list[dict[str, object]] = []

    def emit(kind: str, **data: object) -> None:
        if on_event is not None:
            on_event({"type": kind, "t": round(time.perf_counter() - t0, 3), **data})

    first: PlanRun | None = None

    def finish(outcome: GoalOutcome) -> GoalOutcome:
        outcome.phases = phase_log
        outcome.first = first
        world.restore(initial)
        outcome.metrics.update(metrics)
        outcome.metrics["time_s"] = round(time.perf_counter() - t0, 4)
        outcome.metrics["sim_time_s"] = round(world.sim_time_s - sim0, 4)
        outcome.metrics["rechecks_executed"] = verifier.executions
        outcome.metrics["rechecks_cached"] = verifier.cached
        emit(
            "finished",
            status=outcome.status,
            new_actions=outcome.new_actions,
            reached=outcome.reached or outcome.status in SUCCESS,
        )
        if own_planner:
            planner.close()
        if own_verifier:
            verifier.pool.close()
            for checker in verifier.checkers:
                checker.close()
        return outcome

    try:
        if request.demonstration is not None:
            request.demonstration.check(kb)
        emit("planning")
        first = plan_and_execute(kb, world, request.goal, planner, initial, volatile)
        if first.plan:
            verifier.log_run(kb, record, first)
        if first.reached:
            metrics["plan_length"] = len(first.steps)
            return finish(
                GoalOutcome(
                    JobOutcome.SOLVED_BY_PLANNING,
                    knowledge.with_goal(GoalRecord(request.goal, request.variant, "planned")),
                    list(first.steps),
                    message="reached by planning",
                    reached=True,
                )
            )
        case = "C1" if first.outcome == "no_plan" else "C2"
        metrics["case"] = 1 if case == "C1" else 2
        emit("exploring", case=case, reason=first.message)
        run = GoalRun(
            knowledge,
            kb,
            world,
            request,
            planner,
            initial,
            verifier,
            tuple(volatile),
            protected,
            first,
            case,
            t0,
            on_event,
            should_stop,
            metrics,
            phase_log,
        )
        return finish(method_runner(request.method)(run))
    except Cancelled:
        return finish(GoalOutcome(JobOutcome.CANCELLED, knowledge, message="cancelled"))


def refine_from_failure(
    knowledge: KnowledgeBase,
    first: PlanRun,
    verifier: Verifier,
    protected: Sequence[GoalRecord],
) -> tuple[KnowledgeBase, list[str]] | None:
    """After a goal whose plan failed in execution (case C2) and that was not learned: the
    knowledge with each learned action of the failed plan, from the failing step on, given the
    precondition its use there lacked (a literal over its parameters that holds before each of
    its uses in the plans of the `protected` goals, which work, and not before that use;
    `guards.guard_actions`), if the result still reaches every protected goal. The planner then
    no longer plans the failing plan: the next such goal is explored as C1 rather than failing
    in execution. Returns the knowledge and the actions guarded, or None."""
    if first.failed_at is None or not first.plan:
        return None
    names = {s[0] for s in first.steps[first.failed_at :] if knowledge.domain.meta_action(s[0])}
    if not names or not protected:
        return None
    verified: dict[str, list[Use]] = {}
    for record in protected:
        got = verifier.plan(knowledge, record)
        if got is None:
            continue
        plan, init = got
        for n in names:
            verified.setdefault(n, []).extend(uses(knowledge, plan, init, n))
    out = guard_actions(
        knowledge,
        knowledge,
        first.steps,
        first.init,
        first.failed_at,
        verified,
        verifier.volatile,
    )
    if out is None:
        return None
    refined, guarded = out
    checks = verifier.check_all(refined, list(protected))
    if not checks.ok:
        log.info("refinement of %s breaks %s; not kept", guarded, checks.failed[0].goal)
        return None
    return verifier.stamp(refined), guarded
