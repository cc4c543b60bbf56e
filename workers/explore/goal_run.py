"""One goal's attempt after planning failed: what every method's runner works with (`GoalRun`:
the knowledge, the world in its initial state, the planner, the verifier, the event stream,
the counters) and the runner of the paper's exploration variants (`explore_goal`).

A runner is looked up by method name in the method table (`workers.explore.methods`); it
returns the goal's `GoalOutcome`, which `run_goal` finishes (world restored, timings added)."""

from __future__ import annotations

import random
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace

from domains_store.model import GoalRecord, KnowledgeBase, Literal, MetaAction, MetaStep
from domains_store.outcomes import JobOutcome
from workers.explore.config import ExplorerConfig, preset
from workers.explore.context import EventSink, ExplorationContext, clock_named
from workers.explore.explorer import Explorer
from workers.explore.goal import GoalOutcome, GoalRequest
from workers.explore.guards import (
    Use,
    confine_new_actions,
    guard_actions,
    refute_counterexample,
    uses,
)
from workers.explore.observation import observe_state
from workers.explore.phase import ExplorationResult
from workers.explore.scene_info import scene_vocabulary
from workers.explore.verification import (
    Check,
    Decision,
    PlanRun,
    Verifier,
    goal_entities,
    plan_and_execute,
    verify_extension,
)
from workers.planning.base import Planner, PlanningTask
from workers.world import GeometricWorld, World


@dataclass
class GoalRun:
    """The state of one goal's attempt. `knowledge` is what is kept (for every object it
    knows); `kb` is the same knowledge acting on the world's objects. `first` is the attempt
    by planning that failed, `case` "C1" (no plan) or "C2" (the plan failed when executed).
    `protected` are the recorded goals every kept extension must still reach."""

    knowledge: KnowledgeBase
    kb: KnowledgeBase
    world: World
    request: GoalRequest
    planner: Planner
    initial: int
    verifier: Verifier
    volatile: tuple[str, ...]
    protected: list[GoalRecord]
    first: PlanRun
    case: str
    t0: float
    on_event: EventSink | None = None
    should_stop: Callable[[], bool] | None = None
    metrics: dict[str, float | int] = field(default_factory=dict)
    #: per exploration phase: its time, iterations, runs executed, goal reached, yielded
    phase_log: list[dict[str, object]] = field(default_factory=list)
    #: the checks of the last verified decision
    checks_done: list[dict[str, object]] = field(default_factory=list)
    #: why the first candidates found were not kept
    rejections: list[str] = field(default_factory=list)

    @property
    def record(self) -> GoalRecord:
        """This goal as the knowledge records it once solved."""
        return GoalRecord(self.request.goal, self.request.variant)

    def emit(self, kind: str, **data: object) -> None:
        """Send event `kind` with `data` and the seconds since the goal's run began."""
        if self.on_event is not None:
            self.on_event({"type": kind, "t": round(time.perf_counter() - self.t0, 3), **data})

    def config(self) -> ExplorerConfig:
        """The request's configuration, or its method's preset in the vocabulary of the
        scene."""
        if self.request.config is not None:
            return self.request.config
        cfg = preset(
            self.request.method,
            l_max=self.request.l_max,
            budget_s=self.request.budget_s,
            physics_free=not isinstance(self.world, GeometricWorld),
            vocabulary=scene_vocabulary(self.kb),
        )
        return replace(cfg, clock=self.request.clock)

    # --- verification ----------------------------------------------------------------------
    def verify(
        self, base: KnowledgeBase, candidates: Sequence[KnowledgeBase], goal: tuple[Literal, ...]
    ) -> Decision:
        """Verify `candidates` against `goal` and the protected records (see
        `verify_extension`); records that turn out already lost are protected no longer."""
        record = GoalRecord(goal, self.request.variant)

        def repair(candidate: KnowledgeBase, broken: GoalRecord) -> KnowledgeBase | None:
            """`candidate` with its new actions kept from the plan of `broken`, which they broke."""
            mine = self.verifier.plan(candidate, record)
            theirs = self.verifier.plan(candidate, broken)
            if mine is None or theirs is None:
                return None
            out = confine_new_actions(candidate, base, [mine], theirs, self.volatile)
            if out is None:
                return None
            self.emit("confined", actions=out[1], goal=str(broken))
            return out[0]

        def refute(candidate: KnowledgeBase, check: Check) -> KnowledgeBase | None:
            """`candidate` made to exclude `check`'s counterexample (another planner's plan that
            failed), the robot's own plans of every goal it must reach being the good uses."""
            verified = [
                got
                for r in (record, *self.protected)
                if (got := self.verifier.plan(candidate, r)) is not None
            ]
            failed_at = check.failed_at if check.failed_at is not None else len(check.plan)
            out = refute_counterexample(
                candidate, base, verified, (check.plan, check.init), failed_at, self.volatile
            )
            self.emit(
                "counterexample",
                goal=check.goal,
                planner=check.planner,
                message=check.message,
                repaired=out[1] if out is not None else [],
            )
            return out[0] if out is not None else None

        def on_check(check: Check, role: str) -> None:
            self.emit("verification", **check.to_json(), role=role)

        decision = verify_extension(
            self.verifier,
            base,
            candidates,
            record,
            self.protected,
            on_check,
            repair=repair,
            refute=refute,
        )
        for r in decision.dropped:
            self.protected[:] = [p for p in self.protected if p.key != r.key]
            self.emit("record_dropped", goal=str(r), reason="fails with the old knowledge too")
        if decision.kb is not None:
            self.checks_done[:] = [c.to_json() for c in decision.checks]
        return decision

    def guard_failed(self, base: KnowledgeBase, candidate: KnowledgeBase) -> KnowledgeBase | None:
        """`candidate` with the learned actions of the failed plan guarded (see
        `guards.guard_actions`), their verified uses taken from the recorded goals' plans."""
        first = self.first
        if first.failed_at is None:
            return None
        names = {s[0] for s in first.steps[first.failed_at :] if base.domain.meta_action(s[0])}
        if not names:
            return None
        merged = self.knowledge.with_learned(base)
        verified: dict[str, list[Use]] = {}
        for r in self.protected:
            got = self.verifier.plan(merged, r)
            if got is None:
                continue
            plan, init = got
            for n in names:
                verified.setdefault(n, []).extend(uses(merged, plan, init, n))
        out = guard_actions(
            candidate, base, first.steps, first.init, first.failed_at, verified, self.volatile
        )
        if out is None:
            return None
        self.emit("guarded", actions=out[1])
        return out[0]

    def accept_for(
        self, goal: tuple[Literal, ...], base: KnowledgeBase
    ) -> Callable[[ExplorationResult], ExplorationResult | None]:
        """The explorer's test of a found extension of `base` for `goal`: the result as it
        is kept (verified, perhaps repaired), or None if no variant of it verifies."""

        def accept(found: ExplorationResult) -> ExplorationResult | None:
            tries = [found.kb]
            if found.changed_actions:
                tries.append(keep_both(base, found.kb, found.changed_actions))
            for alt in found.alternatives:
                tries.append(alt)
                guarded = self.guard_failed(base, alt)
                if guarded is not None:
                    tries.append(guarded)
            # verified as it will be kept: for every object the knowledge knows
            knowledge = self.knowledge
            decision = self.verify(
                knowledge.with_learned(base), [knowledge.with_learned(t) for t in tries], goal
            )
            if decision.kb is None:
                self.metrics["candidates_rejected"] = (
                    int(self.metrics.get("candidates_rejected", 0)) + 1
                )
                why = decision.first_failure
                if why is not None and len(self.rejections) < 5:
                    self.rejections.append(f"{why.goal}: {why.message}")
                return None
            # the domain as verified: a repair may have guarded what was tried
            kept = replace(
                tries[decision.index], domain=decision.kb.domain, goals=decision.kb.goals
            )
            if decision.repaired:
                self.emit(
                    "repaired",
                    candidate=decision.index,
                    repairs=decision.repairs,
                    refutations=decision.refutations,
                    message=repair_message(decision.index, decision.repairs, decision.refutations),
                )
                new = [
                    a.name for a in kept.domain.all_actions() if not base.domain.has_action(a.name)
                ]
                changed = [
                    a.name
                    for a in kept.domain.all_actions()
                    if base.domain.has_action(a.name) and base.domain.action(a.name) != a
                ]
                return replace(
                    found, kb=kept, new_actions=tuple(new), changed_actions=tuple(changed)
                )
            return replace(found, kb=kept)

        return accept

    # --- planning and exploring ------------------------------------------------------------
    def plans(self, kb: KnowledgeBase, goal: tuple[Literal, ...]) -> bool:
        """True if the planner finds a plan for `goal` with `kb` from the observed initial
        state."""
        world = self.world
        world.restore(self.initial)
        entities = goal_entities(goal)
        known = set(kb.object_types) | {c for c, _ in kb.domain.constants}
        objects = sorted((set(entities) | set(world.objects_near(list(entities), 1.0))) & known)
        init = observe_state(world, kb, objects, self.volatile)
        return self.planner.solve(PlanningTask.from_kb(kb, init, goal), 30.0).solved

    def explore(
        self,
        kb: KnowledgeBase,
        goal: tuple[Literal, ...],
        cfg: ExplorerConfig,
        accept: Callable[[ExplorationResult], ExplorationResult | None],
    ) -> ExplorationResult:
        """One exploration of `kb` for `goal`; its counters are added to `metrics`, a summary
        of each of its phases to `phase_log`."""
        request = self.request
        ctx = ExplorationContext(
            kb,
            self.world,
            self.planner,
            goal,
            random.Random(request.seed),
            self.initial,
            cfg,
            self.on_event,
            self.should_stop,
        )
        demo = (
            request.demonstration.key_actions()
            if request.demonstration is not None and cfg.use_demonstration
            else ()
        )
        failed_plan = self.first.plan if self.case == "C2" else ()
        explorer = Explorer(ctx, demonstration=demo, failed_plan=failed_plan, accept=accept)
        try:
            return explorer.run()
        finally:
            add = {
                "iterations": explorer.iterations,
                "planner_calls": ctx.counters["planner_calls"],
                "executed_steps": ctx.counters["executed_steps"],
                "exec_cache_hits": ctx.exec_cache.hits,
                "exec_cache_steps_saved": ctx.exec_cache.steps_saved,
                "extensions_rejected": ctx.counters["extensions_rejected"],
                "explore_time_s": ctx.clock.elapsed(),
                **{f"t_{k}": v for k, v in ctx.clock.timers.items()},
            }
            for k, v in add.items():
                self.metrics[k] = round(self.metrics.get(k, 0) + v, 4)
            keep = (
                "phase",
                "time_s",
                "iterations",
                "success",
                "executed",
                "goal_reached",
                "yielded",
            )
            self.phase_log.extend({k: p[k] for k in keep if k in p} for p in explorer.phase_log)
            ctx.exec_cache.clear()


def keep_both(
    base: KnowledgeBase, candidate: KnowledgeBase, changed: Sequence[str]
) -> KnowledgeBase:
    """`candidate` with every action of `changed` back as it is in `base`, and its changed form
    added beside it under a new name (`<name>-v2`, ...): what worked before keeps working, and
    the planner may use the new variant where the old one fails. A changed basic action's
    variant is a meta-action of one step (the skill is the same; only the model differs)."""
    domain = candidate.domain
    for name in changed:
        if not base.domain.has_action(name) or not domain.has_action(name):
            continue
        new_action = domain.action(name)
        k = 2
        while domain.has_action(f"{name}-v{k}"):
            k += 1
        variant_name = f"{name}-v{k}"
        meta = domain.meta_action(name)
        if meta is not None:
            old_meta = base.domain.meta_action(name)
            variant = replace(meta, action=replace(new_action, name=variant_name))
            domain = domain.with_meta_action(variant)
            if old_meta is not None:
                domain = domain.with_meta_action(old_meta)
        else:
            steps = (MetaStep(name, tuple((p.name, p.name) for p in new_action.parameters)),)
            variant = MetaAction(
                replace(new_action, name=variant_name),
                steps,
                description=f"variant of {name} with the preconditions it lacked",
            )
            old = base.domain.action(name)
            actions = tuple(old if a.name == name else a for a in domain.actions)
            domain = replace(domain, actions=actions).with_meta_action(variant)
    return replace(candidate, domain=domain)


def explore_goal(run: GoalRun) -> GoalOutcome:
    """The paper's exploration variants: explore for the goal within the budget, keep the
    first extension that verifies. `learned` with the extended, verified knowledge (recording
    the goal and every protected one), or `not_learned` with the knowledge as it was."""
    request, kb, knowledge = run.request, run.kb, run.knowledge
    case = run.case
    cfg = run.config()
    now = clock_named(cfg.clock)
    t_explore = now()
    # Several goal literals: explore for each one no plan reaches, one at a time, so
    # each learned action is small and later ones can generalize from earlier ones. If
    # what was learned for the parts does not verify for the whole, the whole is explored.
    subgoals: list[tuple[Literal, ...]] = [request.goal]
    #: what became of each literal of a goal of several: planned, learned, not reached
    status: dict[str, str] = {}
    if case == "C1" and len(request.goal) > 1:
        planned = {str(lit): run.plans(kb, (lit,)) for lit in request.goal}
        status = {k: "planned" if v else "not reached" for k, v in planned.items()}
        run.emit(
            "parts",
            literals=[{"literal": k, "reached_by_planning": v} for k, v in planned.items()],
        )
        subgoals = [(lit,) for lit in request.goal if not planned[str(lit)]] or [request.goal]
    rounds = [subgoals] if subgoals == [request.goal] else [subgoals, [request.goal]]

    def parts_said() -> str:
        """`parts: A learned, B planned, C not reached` (empty for a goal of one literal)."""
        if not status:
            return ""
        return "; parts: " + ", ".join(f"{k} {v}" for k, v in status.items())

    reached = False
    reasons: list[str] = []
    for parts in rounds:
        current = kb
        new_actions: list[str] = []
        changed: list[str] = []
        sequence: list[str] = []
        phases: list[str] = []
        ok = True
        for n, sub in enumerate(parts):
            if n and run.plans(current, sub):
                if len(sub) == 1 and str(sub[0]) in status:
                    status[str(sub[0])] = "planned"
                continue
            left = cfg.budget_s - (now() - t_explore)
            if left <= 0:
                ok = False
                break
            share = left / (len(parts) - n)
            result = run.explore(
                current, sub, replace(cfg, budget_s=share), run.accept_for(sub, current)
            )
            reached = reached or result.reached
            if not result.success:
                ok = False
                reasons.append(
                    f"nothing verified for {' '.join(map(str, sub))} within {share:.0f} s"
                )
                break
            current = result.kb
            if len(sub) == 1 and str(sub[0]) in status:
                status[str(sub[0])] = "learned"
            new_actions.extend(a for a in result.new_actions if a not in new_actions)
            changed.extend(a for a in result.changed_actions if a not in changed)
            sequence.extend(str(s) for s in result.sequence)
            phases.append(result.phase)
            run.emit(
                "extended",
                phase=result.phase,
                goal=[str(g) for g in sub],
                new_actions=list(result.new_actions),
                changed_actions=list(result.changed_actions),
            )
        if not ok:
            continue
        if len(parts) > 1:
            whole = run.verify(knowledge, [knowledge.with_learned(current)], request.goal)
            if whole.kb is None:
                reasons.append("what was learned for the parts does not reach the whole goal")
                continue
            current = replace(current, goals=whole.kb.goals)
        run.metrics["time_to_success_s"] = round(now() - t_explore, 4)
        final = plan_and_execute(
            current, run.world, request.goal, run.planner, run.initial, run.volatile
        )
        learned = knowledge.with_learned(current)
        for r in run.protected:  # verified with it: recorded with it
            learned = learned.with_goal(r)
        return GoalOutcome(
            JobOutcome.LEARNED,
            run.verifier.stamp(learned.with_goal(run.record)),
            list(final.steps),
            new_actions,
            changed,
            run.metrics,
            message=f"case {case}, learned in phase {', '.join(phases)}; verified "
            f"with {len(run.checks_done)} check(s){parts_said()}",
            sequence=sequence,
            reached=True,
            checks=list(run.checks_done),
        )
    why = "; ".join(reasons or ["no time left"])
    if run.rejections:
        why += f"; {len(run.rejections)} found but not verified, first: {run.rejections[0]}"
    return GoalOutcome(
        JobOutcome.NOT_LEARNED,
        knowledge,
        message=f"case {case}: {why}{parts_said()}",
        reached=reached,
    )


def repair_message(index: int, repairs: int, refutations: int) -> str:
    """What a `repaired` event says: how the kept extension differs from what was found."""
    parts = []
    if index > 0:
        parts.append(f"candidate {index + 1} was kept (the first did not verify)")
    if repairs:
        parts.append(
            f"{repairs} repair{'s' if repairs > 1 else ''} (an effect that was not "
            "observed dropped, or a broken goal's plan fixed)"
        )
    if refutations:
        parts.append(
            f"{refutations} refutation{'s' if refutations > 1 else ''} (narrowed so "
            "another planner's failing plan is no longer one)"
        )
    return "verified after " + "; ".join(parts) if parts else "verified as found"
