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
import random
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

from domains_store.defaults import DEFAULT_BUDGET_S, DEFAULT_L_MAX
from domains_store.methods import DEFAULT_METHOD
from domains_store.model import GoalRecord, KnowledgeBase, Literal, MetaAction, MetaStep
from domains_store.validation import check_demonstration
from scenarios.vocabulary import DEFAULT_VOCABULARY, SceneVocabulary
from workers.explore.config import ExplorerConfig, preset
from workers.explore.context import Cancelled, ExplorationContext
from workers.explore.explorer import ExplorationResult, Explorer, KeyAction
from workers.explore.guards import Use, confine_new_actions, guard_actions, uses
from workers.explore.mcts import run_mcts
from workers.explore.methods import search_runner
from workers.explore.observation import observe_state
from workers.explore.verification import (
    Check,
    Decision,
    VariantOpener,
    Verifier,
    WorldPool,
    goal_entities,
    plan_and_execute,
    verify_extension,
)
from workers.planning.base import Planner, PlanningTask
from workers.planning.registry import make_planner
from workers.world import GeometricWorld, World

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
        """Raise ValueError (`Invalid`) naming an unknown skill, parameter or object: the
        API's check (`domains_store.validation.check_demonstration`)."""
        check_demonstration(kb, self.skills, self.parameters)


@dataclass(frozen=True)
class GoalRequest:
    """A goal and how to explore for it. `variant` names the scene's initial-state variant the
    world is in ("" for the base scene): it is recorded with the goal once it is solved."""

    goal: tuple[Literal, ...]
    method: str = DEFAULT_METHOD
    budget_s: float = DEFAULT_BUDGET_S
    seed: int = 0
    demonstration: Demonstration | None = None
    l_max: int = DEFAULT_L_MAX
    config: ExplorerConfig | None = None
    variant: str = ""


#: The outcomes that count as success.
SUCCESS = ("solved_by_planning", "learned", "reached_by_search")


@dataclass
class GoalOutcome:
    """What happened to a goal (see the module docstring for `status`)."""

    status: str
    kb: KnowledgeBase
    plan: list[tuple[str, ...]] = field(default_factory=list)
    new_actions: list[str] = field(default_factory=list)
    changed_actions: list[str] = field(default_factory=list)
    metrics: dict[str, float | int] = field(default_factory=dict)
    message: str = ""
    sequence: list[str] = field(default_factory=list)
    #: exploration reached the goal in simulation (whether or not that could be kept)
    reached: bool = False
    #: the checks of the kept knowledge: this goal and every goal recorded before
    checks: list[dict[str, object]] = field(default_factory=list)
    #: per exploration phase: its time, iterations, runs executed, goal reached, yielded
    phases: list[dict[str, object]] = field(default_factory=list)

    @property
    def success(self) -> bool:
        return self.status in SUCCESS

    @property
    def solved_by_planning_after(self) -> bool:
        """True if the kept knowledge reaches the goal by planning alone."""
        return self.status in ("solved_by_planning", "learned")

    def to_json(self) -> dict[str, object]:
        return {
            "status": self.status,
            "success": self.success,
            "reached": self.reached or self.status in SUCCESS,
            "learned": self.status == "learned",
            "plan": [list(s) for s in self.plan],
            "new_actions": self.new_actions,
            "changed_actions": self.changed_actions,
            "solved_by_planning_after": self.solved_by_planning_after,
            "checks": self.checks,
            "phases": self.phases,
            "metrics": self.metrics,
            "message": self.message,
            "sequence": self.sequence,
        }


def _config(request: GoalRequest, world: World, kb: KnowledgeBase) -> ExplorerConfig:
    """The request's configuration, or its method's preset in the vocabulary of `kb`'s scene."""
    if request.config is not None:
        return request.config
    return preset(
        request.method,
        l_max=request.l_max,
        budget_s=request.budget_s,
        physics_free=not isinstance(world, GeometricWorld),
        vocabulary=scene_vocabulary(kb),
    )


def _scene_info(kb: KnowledgeBase) -> Any:
    """The catalog entry of `kb`'s scene, or None if it has none or the catalog lacks it."""
    if not kb.scene:
        return None
    from scenarios.catalog import UnknownScene, get_scene

    try:
        return get_scene(kb.scene)
    except UnknownScene:
        return None


def scene_vocabulary(kb: KnowledgeBase) -> SceneVocabulary:
    """The vocabulary of `kb`'s scene (the default one if it has no catalogued scene)."""
    info = _scene_info(kb)
    return info.vocabulary if info is not None else DEFAULT_VOCABULARY


def volatile_predicates(kb: KnowledgeBase) -> tuple[str, ...]:
    """Predicates of `kb`'s scene that a plan must not take from observation (`in-reach`:
    navigating adds it for the target but cannot delete it for everything else)."""
    return scene_vocabulary(kb).volatile_predicates


def scene_opener(kb: KnowledgeBase, seed: int = 0) -> VariantOpener | None:
    """Opens `kb`'s catalogued scene in a variant, or None if it has no catalogued scene."""
    if _scene_info(kb) is None:
        return None

    def open_variant(variant: str) -> tuple[World, KnowledgeBase]:
        from workers.worlds import open_scene

        return open_scene(kb.scene, variant or None, seed)

    return open_variant


def _plans(
    kb: KnowledgeBase,
    world: World,
    goal: tuple[Literal, ...],
    planner: Planner,
    initial: int,
    volatile: Sequence[str],
) -> bool:
    """True if the planner finds a plan for `goal` from the observed initial state."""
    world.restore(initial)
    entities = goal_entities(goal)
    known = set(kb.object_types) | {c for c, _ in kb.domain.constants}
    objects = sorted((set(entities) | set(world.objects_near(list(entities), 1.0))) & known)
    init = observe_state(world, kb, objects, volatile)
    return planner.solve(PlanningTask.from_kb(kb, init, goal), 30.0).solved


def _explore(
    kb: KnowledgeBase,
    world: World,
    planner: Planner,
    goal: tuple[Literal, ...],
    cfg: ExplorerConfig,
    request: GoalRequest,
    initial: int,
    failed_plan: Sequence[tuple[str, ...]],
    metrics: dict[str, float | int],
    on_event: Callable[[dict[str, object]], None] | None,
    should_stop: Callable[[], bool] | None,
    accept: Callable[[ExplorationResult], ExplorationResult | None],
    phases: list[dict[str, object]],
) -> ExplorationResult:
    """One exploration for `goal`; its counters are added to `metrics`, a summary of each of
    its phases to `phases`."""
    ctx = ExplorationContext(
        kb, world, planner, goal, random.Random(request.seed), initial, cfg, on_event, should_stop
    )
    demo = (
        request.demonstration.key_actions()
        if request.demonstration is not None and cfg.use_demonstration
        else ()
    )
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
            metrics[k] = round(metrics.get(k, 0) + v, 4)
        keep = ("phase", "time_s", "iterations", "success", "executed", "goal_reached", "yielded")
        phases.extend({k: p[k] for k in keep if k in p} for p in explorer.phase_log)
        ctx.exec_cache.clear()


def search_mcts(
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
        vocabulary=scene_vocabulary(kb),
    )
    metrics.update({k: v for k, v in res.metrics.items() if k != "time_s"})
    metrics.update(case=1 if case == "C1" else 2, search_time_s=round(res.time_s, 4))
    sequence = [str(s) for s in res.sequence]
    if res.success:
        metrics["time_to_success_s"] = round(res.time_s, 4)
        msg = f"case {case}: MCTS reached the goal in {len(sequence)} steps"
        return GoalOutcome("reached_by_search", kb, message=msg, sequence=sequence, reached=True)
    msg = f"case {case}: MCTS did not reach the goal ({res.stop_reason}, {res.time_s:.0f} s)"
    return GoalOutcome("not_learned", kb, message=msg)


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
    """Reach `request.goal`: by planning with `kb` if that works, otherwise by exploring. An
    extension is kept only if it is verified (see the module docstring) against this goal and
    against every goal `kb` records plus `protect` (re-checked in their variants' worlds, which
    `verifier` opens; by default one is made for `kb`'s scene). The outcome's knowledge records
    the goal when it was solved.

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
    metrics: dict[str, float | int] = {}
    volatile = volatile_predicates(kb)
    own_verifier = verifier is None
    if verifier is None:
        verifier = Verifier(WorldPool(scene_opener(kb, request.seed)), planner, volatile)
    verifier.pool.register(request.variant, world, initial, scene_kb)
    record = GoalRecord(request.goal, request.variant)
    protected = list(kb.goals)
    for r in protect:
        if r.key not in {p.key for p in protected}:
            protected.append(r)
    protected = [r for r in protected if r.key != record.key]
    checks_done: list[dict[str, object]] = []
    phase_log: list[dict[str, object]] = []
    rejections: list[str] = []  # why the first candidates found were not kept

    def emit(kind: str, **data: object) -> None:
        if on_event is not None:
            on_event({"event": kind, "t": round(time.perf_counter() - t0, 3), **data})

    def finish(outcome: GoalOutcome) -> GoalOutcome:
        outcome.phases = phase_log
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
        return outcome

    def on_check(check: Check, role: str) -> None:
        emit("verification", **check.to_json(), role=role)

    def verify(
        base: KnowledgeBase, candidates: Sequence[KnowledgeBase], goal: tuple[Literal, ...]
    ) -> Decision:
        """Verify `candidates` against `goal` and the protected records (see
        `verify_extension`); records that turn out already lost are protected no longer."""
        record = GoalRecord(goal, request.variant)

        def repair(candidate: KnowledgeBase, broken: GoalRecord) -> KnowledgeBase | None:
            """`candidate` with its new actions kept from the plan of `broken`, which they broke."""
            mine = verifier.plan(candidate, record)
            theirs = verifier.plan(candidate, broken)
            if mine is None or theirs is None:
                return None
            out = confine_new_actions(candidate, base, [mine], theirs, volatile)
            if out is None:
                return None
            emit("confined", actions=out[1], goal=str(broken))
            return out[0]

        decision = verify_extension(
            verifier, base, candidates, record, protected, on_check, repair=repair
        )
        for r in decision.dropped:
            protected[:] = [p for p in protected if p.key != r.key]
            emit("record_dropped", goal=str(r), reason="fails with the old knowledge too")
        if decision.kb is not None:
            checks_done[:] = [c.to_json() for c in decision.checks]
        return decision

    def guard_failed(base: KnowledgeBase, candidate: KnowledgeBase) -> KnowledgeBase | None:
        """`candidate` with the learned actions of the failed plan guarded (see
        `guards.guard_actions`), their verified uses taken from the recorded goals' plans."""
        if first.failed_at is None:
            return None
        names = {s[0] for s in first.steps[first.failed_at :] if base.domain.meta_action(s[0])}
        if not names:
            return None
        merged = knowledge.with_learned(base)
        verified: dict[str, list[Use]] = {}
        for r in protected:
            got = verifier.plan(merged, r)
            if got is None:
                continue
            plan, init = got
            for n in names:
                verified.setdefault(n, []).extend(uses(merged, plan, init, n))
        out = guard_actions(
            candidate, base, first.steps, first.init, first.failed_at, verified, volatile
        )
        if out is None:
            return None
        emit("guarded", actions=out[1])
        return out[0]

    def accept_for(
        goal: tuple[Literal, ...], base: KnowledgeBase
    ) -> Callable[[ExplorationResult], ExplorationResult | None]:
        def accept(found: ExplorationResult) -> ExplorationResult | None:
            tries = [found.kb]
            if found.changed_actions:
                tries.append(keep_both(base, found.kb, found.changed_actions))
            for alt in found.alternatives:
                tries.append(alt)
                guarded = guard_failed(base, alt)
                if guarded is not None:
                    tries.append(guarded)
            # verified as it will be kept: for every object the knowledge knows
            decision = verify(
                knowledge.with_learned(base), [knowledge.with_learned(t) for t in tries], goal
            )
            if decision.kb is None:
                metrics["candidates_rejected"] = int(metrics.get("candidates_rejected", 0)) + 1
                failed = [c for c in decision.checks if not c.ok]
                if failed and len(rejections) < 5:
                    rejections.append(f"{failed[0].goal}: {failed[0].message}")
                return None
            # the domain as verified: a repair may have guarded what was tried
            kept = replace(
                tries[decision.index], domain=decision.kb.domain, goals=decision.kb.goals
            )
            if decision.repaired:
                emit("repaired", candidate=decision.index, changed=list(found.changed_actions))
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

    try:
        if request.demonstration is not None:
            request.demonstration.check(kb)
        emit("planning")
        first = plan_and_execute(kb, world, request.goal, planner, initial, volatile)
        if first.reached:
            metrics["plan_length"] = len(first.steps)
            return finish(
                GoalOutcome(
                    "solved_by_planning",
                    knowledge.with_goal(GoalRecord(request.goal, request.variant, "planned")),
                    list(first.steps),
                    message="reached by planning",
                    reached=True,
                )
            )
        case = "C1" if first.outcome == "no_plan" else "C2"
        metrics["case"] = 1 if case == "C1" else 2
        emit("exploring", case=case, reason=first.message)
        search = search_runner(request.method)  # a baseline that searches, never learns
        if search is not None:
            searched = search(kb, world, request, initial, case, metrics, on_event, should_stop)
            searched.kb = knowledge
            return finish(searched)
        cfg = _config(request, world, kb)
        t_explore = time.perf_counter()
        # Several goal literals: explore for each one no plan reaches, one at a time, so
        # each learned action is small and later ones can generalize from earlier ones. If
        # what was learned for the parts does not verify for the whole, the whole is explored.
        subgoals: list[tuple[Literal, ...]] = [request.goal]
        if case == "C1" and len(request.goal) > 1:
            subgoals = [
                (lit,)
                for lit in request.goal
                if not _plans(kb, world, (lit,), planner, initial, volatile)
            ] or [request.goal]
        rounds = [subgoals] if subgoals == [request.goal] else [subgoals, [request.goal]]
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
                if n and _plans(current, world, sub, planner, initial, volatile):
                    continue
                left = cfg.budget_s - (time.perf_counter() - t_explore)
                if left <= 0:
                    ok = False
                    break
                share = left / (len(parts) - n)
                result = _explore(
                    current,
                    world,
                    planner,
                    sub,
                    replace(cfg, budget_s=share),
                    request,
                    initial,
                    first.plan if case == "C2" else (),
                    metrics,
                    on_event,
                    should_stop,
                    accept_for(sub, current),
                    phase_log,
                )
                reached = reached or result.reached
                if not result.success:
                    ok = False
                    reasons.append(
                        f"nothing verified for {' '.join(map(str, sub))} within {share:.0f} s"
                    )
                    break
                current = result.kb
                new_actions.extend(a for a in result.new_actions if a not in new_actions)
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
            if not ok:
                continue
            if len(parts) > 1:
                whole = verify(knowledge, [knowledge.with_learned(current)], request.goal)
                if whole.kb is None:
                    reasons.append("what was learned for the parts does not reach the whole goal")
                    continue
                current = replace(current, goals=whole.kb.goals)
            metrics["time_to_success_s"] = round(time.perf_counter() - t_explore, 4)
            final = plan_and_execute(current, world, request.goal, planner, initial, volatile)
            learned = knowledge.with_learned(current)
            for r in protected:  # verified with it: recorded with it
                learned = learned.with_goal(r)
            return finish(
                GoalOutcome(
                    "learned",
                    verifier.stamp(learned.with_goal(record)),
                    list(final.steps),
                    new_actions,
                    changed,
                    metrics,
                    message=f"case {case}, learned in phase {', '.join(phases)}; verified "
                    f"with {len(checks_done)} check(s)",
                    sequence=sequence,
                    reached=True,
                    checks=list(checks_done),
                )
            )
        why = "; ".join(reasons or ["no time left"])
        if rejections:
            why += f"; {len(rejections)} found but not verified, first: {rejections[0]}"
        return finish(
            GoalOutcome(
                "not_learned",
                knowledge,
                message=f"case {case}: {why}",
                reached=reached,
            )
        )
    except Cancelled:
        return finish(GoalOutcome("cancelled", knowledge, message="cancelled"))
