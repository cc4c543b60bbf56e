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
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass

from domains_store.model import GoalRecord, KnowledgeBase
from domains_store.outcomes import JobOutcome
from workers.explore.acceptance import keep_both, learned_after_failure, verified_uses
from workers.explore.context import Cancelled, EventSink
from workers.explore.goal import SUCCESS, Demonstration, GoalOutcome, GoalRequest
from workers.explore.goal_setup import GoalRunLog, GoalRunSetup, emit_since
from workers.explore.guards import guard_actions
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
    volatile = volatile_predicates(kb)
    with _tools(kb, request.seed, volatile, planner, verifier) as (planner, verifier):
        if initial_state is not None:
            world.restore(initial_state)
        initial = world.save() if initial_state is None else initial_state
        verifier.pool.register(request.variant, world, initial, scene_kb)
        end = _Finisher(world, initial, t0, sim0, verifier, on_event)
        first: PlanRun | None = None
        runlog: GoalRunLog | None = None
        try:
            if request.demonstration is not None:
                request.demonstration.check(kb)
            end.emit("planning")
            first = plan_and_execute(kb, world, request.goal, planner, initial, volatile)
            if first.plan:
                verifier.log_run(kb, GoalRecord(request.goal, request.variant), first)
            if first.reached:
                return end.finish(_solved_by_planning(knowledge, request, first), first, None)
            setup = GoalRunSetup(
                knowledge=knowledge,
                kb=kb,
                world=world,
                initial=initial,
                request=request,
                planner=planner,
                verifier=verifier,
                volatile=tuple(volatile),
                protected=_protected(kb, protect, request),
                first=first,
                t0=t0,
                on_event=on_event,
                should_stop=should_stop,
            )
            runlog = GoalRunLog(setup.case)
            end.emit("exploring", case=setup.case, reason=first.message)
            return end.finish(method_runner(request.method)(setup, runlog), first, runlog)
        except Cancelled:
            cancelled = GoalOutcome(JobOutcome.CANCELLED, knowledge, message="cancelled")
            return end.finish(cancelled, first, runlog)


@contextmanager
def _tools(
    kb: KnowledgeBase,
    seed: int,
    volatile: Sequence[str],
    planner: Planner | None,
    verifier: Verifier | None,
) -> Iterator[tuple[Planner, Verifier]]:
    """The planner and the verifier a goal's run uses: those given, or made now (the
    default planner; a verifier over the worlds of `kb`'s scene opened with `seed`, with the
    `volatile` predicates, the planner and the soundness checkers). After: what was made here
    is closed (the verifier's worlds and checkers with it); what was given is left open."""
    own_planner = planner is None
    planner = planner or make_planner()
    own_verifier = verifier is None
    if verifier is None:
        checkers = make_checkers()
        verifier = Verifier(WorldPool(scene_opener(kb, seed)), planner, volatile, checkers=checkers)
    try:
        yield planner, verifier
    finally:
        if own_planner:
            planner.close()
        if own_verifier:
            verifier.pool.close()
            for checker in verifier.checkers:
                checker.close()


def _protected(
    kb: KnowledgeBase, protect: Sequence[GoalRecord], request: GoalRequest
) -> tuple[GoalRecord, ...]:
    """The goals every kept extension must still reach: those `kb` records, then those of
    `protect` it does not, each once, without the request's own goal."""
    record = GoalRecord(request.goal, request.variant)
    protected = list(kb.goals)
    for r in protect:
        if r.key not in {p.key for p in protected}:
            protected.append(r)
    return tuple(r for r in protected if r.key != record.key)


def _solved_by_planning(
    knowledge: KnowledgeBase, request: GoalRequest, first: PlanRun
) -> GoalOutcome:
    """The outcome of a goal planning reached: `knowledge` recording it as planned."""
    return GoalOutcome(
        JobOutcome.SOLVED_BY_PLANNING,
        knowledge.with_goal(GoalRecord(request.goal, request.variant, "planned")),
        list(first.steps),
        metrics={"plan_length": len(first.steps)},
        message="reached by planning",
        reached=True,
    )


@dataclass(frozen=True)
class _Finisher:
    """What `run_goal` finishes every outcome with: the world and its initial state, when the
    run began (`perf_counter`, the world's simulated seconds), the verifier, the event sink."""

    world: World
    initial: int
    t0: float
    sim0: float
    verifier: Verifier
    on_event: EventSink | None

    def emit(self, kind: str, **data: object) -> None:
        """Send event `kind` with `data` and the seconds since the run began."""
        emit_since(self.on_event, self.t0, kind, **data)

    def finish(
        self, outcome: GoalOutcome, first: PlanRun | None, runlog: GoalRunLog | None
    ) -> GoalOutcome:
        """`outcome` with the first attempt, the runner's phases and counters (from `runlog`,
        if a runner ran), the run's times and the verifier's re-check counts; a `finished`
        event announces it. After: the world is in its initial state."""
        outcome.phases = runlog.phases if runlog is not None else []
        outcome.first = first
        self.world.restore(self.initial)
        outcome.metrics.update(runlog.metrics if runlog is not None else {})
        outcome.metrics["time_s"] = round(time.perf_counter() - self.t0, 4)
        outcome.metrics["sim_time_s"] = round(self.world.sim_time_s - self.sim0, 4)
        outcome.metrics["rechecks_executed"] = self.verifier.executions
        outcome.metrics["rechecks_cached"] = self.verifier.cached
        self.emit(
            "finished",
            status=outcome.status,
            new_actions=outcome.new_actions,
            reached=outcome.reached or outcome.status in SUCCESS,
        )
        return outcome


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
    names = learned_after_failure(knowledge, first)
    if not names or not protected:
        return None
    verified = verified_uses(verifier, knowledge, protected, names)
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
