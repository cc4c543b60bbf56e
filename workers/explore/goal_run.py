"""The runner of the paper's exploration variants (`explore_goal`): explore for a goal planning
did not reach, keep the first extension that verifies.

A runner is looked up by method name in the method table (`workers.explore.methods`); it gets
the run's set-up and log (`goal_setup`) and returns the goal's `GoalOutcome`, which
`run_goal` finishes (world restored, timings added)."""

from __future__ import annotations

import random
from collections.abc import Callable
from dataclasses import dataclass, field, replace

from domains_store.model import KnowledgeBase, Literal
from domains_store.outcomes import JobOutcome
from workers.explore.acceptance import accept_for, verify
from workers.explore.config import ExplorerConfig
from workers.explore.context import ExplorationContext, clock_named
from workers.explore.explorer import Explorer
from workers.explore.goal import GoalOutcome
from workers.explore.goal_setup import GoalRunLog, GoalRunSetup
from workers.explore.phase import ExplorationResult
from workers.explore.verification import plan_and_execute

Goal = tuple[Literal, ...]


def explore_once(
    setup: GoalRunSetup,
    runlog: GoalRunLog,
    kb: KnowledgeBase,
    goal: Goal,
    cfg: ExplorerConfig,
    accept: Callable[[ExplorationResult], ExplorationResult | None],
) -> ExplorationResult:
    """One exploration of `kb` for `goal` (the request's demonstration if `cfg` uses it; in
    case C2 the failed plan). After, also when it raised: its counters are added to
    `runlog`'s metrics and a summary of each of its phases to its phases."""
    request = setup.request
    ctx = ExplorationContext(
        kb,
        setup.world,
        setup.planner,
        goal,
        random.Random(request.seed),
        setup.initial,
        cfg,
        setup.on_event,
        setup.should_stop,
    )
    demo = (
        request.demonstration.key_actions()
        if request.demonstration is not None and cfg.use_demonstration
        else ()
    )
    failed_plan = setup.first.plan if setup.case == "C2" else ()
    explorer = Explorer(ctx, demonstration=demo, failed_plan=failed_plan, accept=accept)
    try:
        return explorer.run()
    finally:
        runlog.add_counts(
            {
                "iterations": explorer.iterations,
                "planner_calls": ctx.counters["planner_calls"],
                "executed_steps": ctx.counters["executed_steps"],
                "exec_cache_hits": ctx.exec_cache.hits,
                "exec_cache_steps_saved": ctx.exec_cache.steps_saved,
                "extensions_rejected": ctx.counters["extensions_rejected"],
                "explore_time_s": ctx.clock.elapsed(),
                **{f"t_{k}": v for k, v in ctx.clock.timers.items()},
            }
        )
        runlog.add_phases(explorer.phase_log)
        ctx.exec_cache.clear()


@dataclass
class _Tally:
    """What `explore_goal` found over its rounds (private to it): what became of each literal
    of a goal of several (planned, learned, not reached; empty for a goal of one), whether
    any exploration reached the goal, why rounds failed."""

    status: dict[str, str]
    reached: bool = False
    reasons: list[str] = field(default_factory=list)

    def mark(self, sub: Goal, how: str) -> None:
        """Say `how` the part `sub` was reached, if it is one of the goal's literals."""
        if len(sub) == 1 and str(sub[0]) in self.status:
            self.status[str(sub[0])] = how

    def parts_said(self) -> str:
        """`; parts: A learned, B planned, C not reached` (empty for a goal of one literal)."""
        if not self.status:
            return ""
        return "; parts: " + ", ".join(f"{k} {v}" for k, v in self.status.items())


@dataclass
class _Extended:
    """What one round has learned so far (private to `explore_goal`): the knowledge extended
    part after part, the actions new and changed, the sequences and the phases that found
    them, in order."""

    kb: KnowledgeBase
    new_actions: list[str] = field(default_factory=list)
    changed: list[str] = field(default_factory=list)
    sequence: list[str] = field(default_factory=list)
    phases: list[str] = field(default_factory=list)

    def add(self, result: ExplorationResult) -> None:
        """Continue from `result`'s knowledge; add what it learned (each action once)."""
        self.kb = result.kb
        self.new_actions.extend(a for a in result.new_actions if a not in self.new_actions)
        self.changed.extend(a for a in result.changed_actions if a not in self.changed)
        self.sequence.extend(str(s) for s in result.sequence)
        self.phases.append(result.phase)


def _rounds(setup: GoalRunSetup) -> tuple[list[list[Goal]], _Tally]:
    """The rounds to explore in, each a list of parts, and the tally they start from.

    A goal of several literals in case C1: each literal no plan reaches is explored alone,
    one at a time (so each learned action is small and later ones can generalize from earlier
    ones); if what was learned for the parts does not verify for the whole, a second round
    explores the whole (a `parts` event says which literals planning reaches). Otherwise one
    round of the whole goal."""
    goal = setup.request.goal
    subgoals: list[Goal] = [goal]
    status: dict[str, str] = {}
    if setup.case == "C1" and len(goal) > 1:
        planned = {str(lit): setup.plans(setup.kb, (lit,)) for lit in goal}
        status = {k: "planned" if v else "not reached" for k, v in planned.items()}
        setup.emit(
            "parts",
            literals=[{"literal": k, "reached_by_planning": v} for k, v in planned.items()],
        )
        subgoals = [(lit,) for lit in goal if not planned[str(lit)]] or [goal]
    rounds = [subgoals] if subgoals == [goal] else [subgoals, [goal]]
    return rounds, _Tally(status)


def _explore_round(
    setup: GoalRunSetup,
    runlog: GoalRunLog,
    parts: list[Goal],
    cfg: ExplorerConfig,
    elapsed: Callable[[], float],
    tally: _Tally,
) -> _Extended | None:
    """Explore for each of `parts` in turn, each extending what the ones before learned (a
    part after the first that this already plans is skipped), within what is left of
    `cfg.budget_s` (`elapsed` seconds are spent), shared evenly among the parts still to go.
    What was learned for every part, or None (with the reason in `tally`) when one was not
    learned or no time was left. After: `tally` says what became of each part; an `extended`
    event announced each part learned."""
    extended = _Extended(setup.kb)
    for n, sub in enumerate(parts):
        if n and setup.plans(extended.kb, sub):
            tally.mark(sub, "planned")
            continue
        left = cfg.budget_s - elapsed()
        if left <= 0:
            return None
        share = left / (len(parts) - n)
        base = extended.kb
        result = explore_once(
            setup,
            runlog,
            base,
            sub,
            replace(cfg, budget_s=share),
            accept_for(setup, runlog, sub, base),
        )
        tally.reached = tally.reached or result.reached
        if not result.success:
            tally.reasons.append(
                f"nothing verified for {' '.join(map(str, sub))} within {share:.0f} s"
            )
            return None
        extended.add(result)
        tally.mark(sub, "learned")
        setup.emit(
            "extended",
            phase=result.phase,
            goal=[str(g) for g in sub],
            new_actions=list(result.new_actions),
            changed_actions=list(result.changed_actions),
        )
    return extended


def _verify_whole(
    setup: GoalRunSetup, runlog: GoalRunLog, extended: _Extended, tally: _Tally
) -> KnowledgeBase | None:
    """What was learned for the parts of a goal of several, verified for the whole goal: the
    knowledge with the goals as verified, or None (the reason in `tally`)."""
    knowledge = setup.knowledge
    whole = verify(
        setup, runlog, knowledge, [knowledge.with_learned(extended.kb)], setup.request.goal
    )
    if whole.kb is None:
        tally.reasons.append("what was learned for the parts does not reach the whole goal")
        return None
    return replace(extended.kb, goals=whole.kb.goals)


def _learned(
    setup: GoalRunSetup, runlog: GoalRunLog, extended: _Extended, tally: _Tally
) -> GoalOutcome:
    """The `learned` outcome of `extended` (verified): the knowledge kept for every object it
    knows, recording this goal and every goal still protected (verified with it), stamped;
    the plan it now makes for the goal, executed from the initial state."""
    request = setup.request
    final = plan_and_execute(
        extended.kb, setup.world, request.goal, setup.planner, setup.initial, setup.volatile
    )
    learned = setup.knowledge.with_learned(extended.kb)
    for r in runlog.protected(setup.protected):  # verified with it: recorded with it
        learned = learned.with_goal(r)
    checks = runlog.checks
    return GoalOutcome(
        JobOutcome.LEARNED,
        setup.verifier.stamp(learned.with_goal(setup.record)),
        list(final.steps),
        extended.new_actions,
        extended.changed,
        runlog.metrics,
        message=f"case {setup.case}, learned in phase {', '.join(extended.phases)}; verified "
        f"with {len(checks)} check(s){tally.parts_said()}",
        sequence=extended.sequence,
        reached=True,
        checks=checks,
    )


def _not_learned(setup: GoalRunSetup, runlog: GoalRunLog, tally: _Tally) -> GoalOutcome:
    """The `not_learned` outcome: the knowledge as it was, and why (each round's reason, how
    many candidates did not verify and the first one's failure)."""
    why = "; ".join(tally.reasons or ["no time left"])
    rejections = runlog.rejections
    if rejections:
        why += f"; {len(rejections)} found but not verified, first: {rejections[0]}"
    return GoalOutcome(
        JobOutcome.NOT_LEARNED,
        setup.knowledge,
        message=f"case {setup.case}: {why}{tally.parts_said()}",
        reached=tally.reached,
    )


def explore_goal(setup: GoalRunSetup, runlog: GoalRunLog) -> GoalOutcome:
    """The paper's exploration variants: explore for the goal within the budget, in rounds
    (`_rounds`), keep the first extension that verifies. `learned` with the extended,
    verified knowledge (recording the goal and every protected one), or `not_learned` with
    the knowledge as it was. After: `runlog` has the counters, the phases, the checks."""
    cfg = setup.config()
    now = clock_named(cfg.clock)
    t_explore = now()

    def elapsed() -> float:
        """Seconds of the budget's clock since exploring began."""
        return now() - t_explore

    rounds, tally = _rounds(setup)
    for parts in rounds:
        extended = _explore_round(setup, runlog, parts, cfg, elapsed, tally)
        if extended is None:
            continue
        if len(parts) > 1:
            whole = _verify_whole(setup, runlog, extended, tally)
            if whole is None:
                continue
            extended.kb = whole
        runlog.set_metrics({"time_to_success_s": round(elapsed(), 4)})
        return _learned(setup, runlog, extended, tally)
    return _not_learned(setup, runlog, tally)
