"""Verified knowledge: plan with it, execute the plan, see the goal hold.

The paper counts a goal as learned only when the planner, using the extended domain, devises a
plan that, executed, reaches it. `plan_and_execute` is that test, from a saved initial state;
`Verifier` applies it to a goal and to every goal a knowledge base records (no forgetting),
in the worlds of their initial-state variants (`WorldPool`), and skips the execution of a plan
it has already seen succeed with the same actions and positions (execution is deterministic).
"""

from __future__ import annotations

import hashlib
import logging
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace

from domains_store.model import (
    Action,
    Atom,
    Domain,
    GoalRecord,
    KnowledgeBase,
    Literal,
    MetaAction,
    Position,
)
from workers.execution import execute_step, goal_holds
from workers.explore.observation import observe_state
from workers.planning.base import Planner, PlanningTask
from workers.world import World

log = logging.getLogger(__name__)

#: Opens the scene in an initial-state variant ("" for the base scene): (world, its objects).
VariantOpener = Callable[[str], tuple[World, KnowledgeBase]]


@dataclass(frozen=True)
class PlanRun:
    """What planning and then executing a goal gave.

    `outcome` is `reached`, `no_plan` or `failed_execution`; `plan` is the first plan, `steps`
    what was executed (or, on failure, executed and still to do)."""

    outcome: str
    plan: tuple[tuple[str, ...], ...] = ()
    steps: tuple[tuple[str, ...], ...] = ()
    message: str = ""
    replans: int = 0
    #: the index in `steps` of the step that failed (None: none did)
    failed_at: int | None = None
    #: the robot's view of the initial state the plan was made from
    init: frozenset[Atom] = frozenset()
    #: when a meta-action's steps all ran but one of its own (net) effects was not observed:
    #: that ground effect (the step is `steps[failed_at]`)
    unobserved: Literal | None = None

    @property
    def reached(self) -> bool:
        return self.outcome == "reached"


def goal_entities(goal: Sequence[Literal]) -> tuple[str, ...]:
    """The objects the goal mentions, in order of appearance."""
    out: list[str] = []
    for lit in goal:
        for a in lit.atom.args:
            if a not in out:
                out.append(a)
    return tuple(out)


def objects_for_goal(
    world: World, kb: KnowledgeBase, goal: Sequence[Literal], radius: float
) -> list[str]:
    entities = goal_entities(goal)
    known = set(kb.object_types) | {c for c, _ in kb.domain.constants}
    return sorted((set(entities) | set(world.objects_near(list(entities), radius))) & known)


def plan_and_execute(
    kb: KnowledgeBase,
    world: World,
    goal: tuple[Literal, ...],
    planner: Planner,
    initial_state: int,
    volatile: Sequence[str] = (),
    timeout_s: float = 30.0,
) -> PlanRun:
    """Plan from the observed initial state and execute the plan, as it is, with verification.
    The domain is the whole model: nothing outside it decides what the plan may rely on, so a
    plan that fails here fails for any executor. `volatile` predicates are not measured (the
    robot knows them only from its own actions, as the domain says).

    Before: any world state (the initial one is restored). After: the world where the
    execution stopped."""
    world.restore(initial_state)
    objects = objects_for_goal(world, kb, goal, 1.0)
    init = observe_state(world, kb, objects, volatile)
    result = planner.solve(PlanningTask.from_kb(kb, init, goal), timeout_s)
    if not result.solved:
        return PlanRun("no_plan", message=result.message or result.status.value, init=init)
    plan = tuple(tuple(s) for s in result.plan)
    return execute_from(kb, world, goal, plan, initial_state, init)


Plan = tuple[tuple[str, ...], ...]


@dataclass
class Branches:
    """Where plans of one goal part: the prefixes (`wanted`) after which a later plan goes
    another way, and the world states saved there once executed (`saved`), so that the later
    plan starts from the state rather than from the beginning."""

    wanted: frozenset[Plan]
    saved: dict[Plan, int] = field(default_factory=dict)


def branch_points(plans: Sequence[Plan]) -> Branches:
    """The longest prefix each plan shares with an earlier one (empty ones left out)."""
    wanted: set[Plan] = set()
    for i, plan in enumerate(plans):
        best = 0
        for other in plans[:i]:
            k = 0
            while k < min(len(plan), len(other)) and plan[k] == other[k]:
                k += 1
            best = max(best, k)
        if best:
            wanted.add(plan[:best])
    return Branches(frozenset(wanted))


def execute_from(
    kb: KnowledgeBase,
    world: World,
    goal: tuple[Literal, ...],
    plan: Plan,
    initial_state: int,
    init: frozenset[Atom] = frozenset(),
    branches: Branches | None = None,
) -> PlanRun:
    """Execute `plan` with verification from `initial_state` (restored first) and see the
    goal hold at the end. `init` is the model state the plan was made from (kept in the run).
    With `branches`, the run starts after the longest prefix of `plan` whose state is saved
    there (execution is deterministic: the same steps from the same state end the same way),
    and saves the states after the prefixes it wants.

    After: the world where the execution stopped."""
    start = 0
    if branches is not None:
        start = max((len(p) for p in branches.saved if plan[: len(p)] == p), default=0)
    if start:
        assert branches is not None
        world.restore(branches.saved[plan[:start]])
    else:
        world.restore(initial_state)
    for i, step in enumerate(plan):
        if i < start:
            continue
        rep = execute_step(world, kb, step, index=i)
        if (
            rep.success
            and branches is not None
            and plan[: i + 1] in branches.wanted
            and plan[: i + 1] not in branches.saved
        ):
            branches.saved[plan[: i + 1]] = world.save()
        if not rep.success:
            return PlanRun(
                "failed_execution",
                plan,
                plan,
                f"step {i} {' '.join(step)} failed: {rep.reason}",
                0,
                i,
                init,
                rep.failed_effect if rep.net_effect else None,
            )
    if goal_holds(world, goal):
        return PlanRun("reached", plan, plan, "", 0, None, init)
    return PlanRun(
        "failed_execution",
        plan,
        plan,
        "plan executed but the goal does not hold",
        0,
        len(plan),
        init,
    )


@dataclass
class WorldEntry:
    """A world of one variant with its initial state saved and the scene's objects in it."""

    world: World
    initial_state: int
    scene_kb: KnowledgeBase | None
    owned: bool


class WorldPool:
    """Worlds of one scene by initial-state variant, opened on first use and kept open (a
    re-check in a variant then costs one restore). The caller's own world is registered; the
    pool closes only the worlds it opened."""

    def __init__(self, opener: VariantOpener | None = None) -> None:
        self.opener = opener
        self.entries: dict[str, WorldEntry] = {}

    def register(
        self, variant: str, world: World, initial_state: int, scene_kb: KnowledgeBase | None
    ) -> None:
        """Use `world` (in `initial_state`) for `variant`; a world the pool opened itself for
        it stays the pool's to close."""
        have = self.entries.get(variant)
        owned = have is not None and have.owned and have.world is world
        if have is not None and have.world is world and scene_kb is None:
            scene_kb = have.scene_kb
        self.entries[variant] = WorldEntry(world, initial_state, scene_kb, owned)

    def get(self, variant: str) -> WorldEntry | None:
        """The variant's world, opened now if needed; None if it cannot be opened."""
        entry = self.entries.get(variant)
        if entry is None and self.opener is not None:
            world, scene_kb = self.opener(variant)
            entry = WorldEntry(world, world.save(), scene_kb, owned=True)
            self.entries[variant] = entry
        return entry

    def close(self) -> None:
        for entry in self.entries.values():
            if entry.owned:
                entry.world.close()
        self.entries.clear()


@dataclass(frozen=True)
class Check:
    """One goal checked against a knowledge base."""

    goal: str
    variant: str
    ok: bool
    how: str  # executed | cached | error
    message: str = ""
    plan_length: int = 0
    time_s: float = 0.0
    #: a meta-action step whose own (net) effect `unobserved` was not seen after its steps ran,
    #: and the steps the plan had after it
    failed_step: tuple[str, ...] | None = None
    unobserved: Literal | None = None
    later_steps: tuple[tuple[str, ...], ...] = ()
    #: the planner whose plan failed (a counterexample when it is not the robot's own)
    planner: str = ""
    #: the failed plan, the model state it was made from, and the index of its failing step
    plan: tuple[tuple[str, ...], ...] = ()
    init: frozenset[Atom] = frozenset()
    failed_at: int | None = None
    #: distinct plans checked (the robot's planner's and the other planners')
    plans_checked: int = 0

    def to_json(self) -> dict[str, object]:
        out: dict[str, object] = {
            "goal": self.goal,
            "variant": self.variant,
            "ok": self.ok,
            "how": self.how,
            "message": self.message,
            "plan_length": self.plan_length,
            "time_s": round(self.time_s, 3),
            "plans_checked": self.plans_checked,
        }
        if self.planner:
            out["planner"] = self.planner
        return out


@dataclass
class Verification:
    """The checks of one candidate knowledge base."""

    checks: list[Check] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return all(c.ok for c in self.checks)

    @property
    def failed(self) -> list[Check]:
        return [c for c in self.checks if not c.ok]


def plan_fingerprint(kb: KnowledgeBase, plan: Sequence[tuple[str, ...]]) -> tuple[object, ...]:
    """What executing `plan` with `kb` depends on: the definitions of the actions it uses (meta
    steps included, recursively) and the positions its arguments and hidden values name."""
    domain = kb.domain
    names: list[str] = []
    values: set[str] = set()
    todo = [s[0] for s in plan]
    for s in plan:
        values.update(s[1:])
    while todo:
        name = todo.pop()
        if name in names:
            continue
        names.append(name)
        meta = domain.meta_action(name)
        if meta is not None:
            for step in meta.steps:
                todo.append(step.action)
                values.update(v for _, v in step.hidden if isinstance(v, str))
    positions: list[Position] = sorted(
        kb.position_index[v] for v in values if v in kb.position_index
    )
    return (
        tuple(sorted((n, domain.action(n), domain.meta_action(n)) for n in names)),
        tuple(positions),
    )


def plan_digest(plan: Sequence[tuple[str, ...]], fingerprint: object) -> str:
    """A digest of `plan` and its `plan_fingerprint`: equal digests, same execution. The
    fingerprint is made of frozen dataclasses, tuples, strings and floats, whose `repr` is the
    same in every process."""
    text = repr((tuple(tuple(s) for s in plan), fingerprint))
    return hashlib.sha256(text.encode()).hexdigest()[:32]


#: executed plans a verifier keeps for the evidence of learned actions
RUN_LOG = 1000


class Verifier:
    """Checks goals against knowledge by planning and executing, in the pool's worlds.

    Soundness: besides the robot's own `planner`, each of `checkers` (other planners) plans the
    goal from the same observed state, and every distinct plan is executed: a model is kept
    only if any planner's plan works, not only the one the robot happened to find. A plan seen
    to succeed (in this verifier, or among a record's `verified` digests) is not executed again
    for the same goal while what it depends on is unchanged; `stamp` writes the digests of the
    plans this verifier saw succeed into a knowledge base's records."""

    def __init__(
        self,
        pool: WorldPool,
        planner: Planner,
        volatile: Sequence[str] = (),
        timeout_s: float = 30.0,
        checkers: Sequence[Planner] = (),
    ) -> None:
        self.pool = pool
        self.planner = planner
        self.volatile = tuple(volatile)
        self.timeout_s = timeout_s
        self.checkers = tuple(checkers)
        #: (goal key) -> digests of the plans seen to succeed for it (executed here, or
        #: cached), newest last: what `stamp` may write
        self._digests: dict[tuple[str, str], list[str]] = {}
        #: (goal key) -> digests of the plans this verifier executed successfully
        self._ran: dict[tuple[str, str], set[str]] = {}
        #: every plan executed, with the knowledge and the goal it was for (the newest
        #: `RUN_LOG` of them): the evidence of the learned actions they used
        self.runs: list[tuple[KnowledgeBase, GoalRecord, PlanRun]] = []
        self.executions = 0
        self.cached = 0

    def _plans(self, task: PlanningTask) -> list[tuple[str, tuple[tuple[str, ...], ...]]]:
        """(planner name, plan) of every checker that finds a plan for `task` and whose plan is
        not one found before it (the robot's own planner is asked by the caller)."""
        out: list[tuple[str, tuple[tuple[str, ...], ...]]] = []
        for checker in self.checkers:
            got = checker.solve(task, self.timeout_s)
            if got.solved:
                plan = tuple(tuple(s) for s in got.plan)
                if all(plan != p for _, p in out):
                    out.append((checker.name, plan))
        return out

    def check(
        self, kb: KnowledgeBase, record: GoalRecord, fresh: bool = False, own_only: bool = False
    ) -> Check:
        """Plan `record`'s goal with `kb` in its variant's world and execute the plan, then the
        distinct plans of the `checkers` (each unless the same plan with the same actions was
        seen to succeed, and not `fresh`; with `own_only`, the robot's plan alone: does the
        knowledge reach the goal at all). The first plan that fails makes the check fail:
        with the robot's own planner as `planner` the goal is not reached, with another a
        counterexample to the model. A crash is a failed check."""
        t0 = time.perf_counter()
        goal_text, variant = record.key
        try:
            entry = self.pool.get(variant)
        except Exception as exc:  # a world that cannot be opened verifies nothing
            log.warning("cannot open variant %r for a re-check: %s", variant, exc)
            return Check(goal_text, variant, False, "error", f"cannot open the scene: {exc}")
        if entry is None:
            return Check(goal_text, variant, False, "error", f"no world for variant {variant!r}")
        work = kb.on_scene_objects(entry.scene_kb) if entry.scene_kb is not None else kb
        branches = Branches(frozenset())
        try:
            init_objects = objects_for_goal(entry.world, work, record.goal, 1.0)
            entry.world.restore(entry.initial_state)
            init = observe_state(entry.world, work, init_objects, self.volatile)
            task = PlanningTask.from_kb(work, init, record.goal)
            result = self.planner.solve(task, self.timeout_s)
            if not result.solved:
                msg = result.message or result.status.value
                return Check(goal_text, variant, False, "executed", f"no plan: {msg}", 0, _dt(t0))
            own = tuple(tuple(s) for s in result.plan)
            plans = [(self.planner.name, own)]
            if not own_only:
                plans += [(n, p) for n, p in self._plans(task) if p != own]
            branches = branch_points([p for _, p in plans])
            failed, executed = self._run_plans(
                work, entry, record, plans, init, branches, fresh, t0
            )
            if failed is not None:
                return failed
        except Exception as exc:
            log.exception("re-check of %s crashed", record)
            return Check(goal_text, variant, False, "error", f"{type(exc).__name__}: {exc}")
        finally:
            try:
                entry.world.restore(entry.initial_state)
                for sid in branches.saved.values():
                    entry.world.free(sid)
            except Exception:  # the next use restores again
                log.debug("could not restore after a re-check", exc_info=True)
        how = "executed" if executed else "cached"
        return Check(goal_text, variant, True, how, "", len(own), _dt(t0), plans_checked=len(plans))

    def _run_plans(
        self,
        work: KnowledgeBase,
        entry: WorldEntry,
        record: GoalRecord,
        plans: Sequence[tuple[str, Plan]],
        init: frozenset[Atom],
        branches: Branches,
        fresh: bool,
        t0: float,
    ) -> tuple[Check | None, int]:
        """(the failed check, or None if every plan reached the goal; the plans executed):
        each of `plans` (planner, plan) executed from the variant's initial state in order,
        unless seen to succeed before (and not `fresh`), up to the first that fails. After:
        the digests of the plans that succeeded are noted, and every run is in `runs`."""
        known = self._ran.get(record.key, set()) | set(record.verified_digests)
        executed = 0
        for name, plan in plans:
            digest = plan_digest(plan, plan_fingerprint(work, plan))
            if not fresh and digest in known:
                self.cached += 1
                self._note(record.key, digest)
                continue
            self.executions += 1
            executed += 1
            run = execute_from(
                work, entry.world, record.goal, plan, entry.initial_state, init, branches
            )
            self.log_run(work, record, run)
            if run.reached:
                self._note(record.key, digest)
                self._ran.setdefault(record.key, set()).add(digest)
                known.add(digest)
                continue
            return self._failed(record, name, plan, run, init, len(plans), t0), executed
        return None, executed

    def _failed(
        self,
        record: GoalRecord,
        name: str,
        plan: Plan,
        run: PlanRun,
        init: frozenset[Atom],
        plans: int,
        t0: float,
    ) -> Check:
        """The failed check of `record` whose plan `plan` of planner `name` (one of `plans`)
        did not reach the goal in `run`, the check begun at `t0`: where and why it failed,
        named by the planner if it is not the robot's own."""
        goal_text, variant = record.key
        failed_step: tuple[str, ...] | None = None
        later: tuple[tuple[str, ...], ...] = ()
        if run.unobserved is not None and run.failed_at is not None:
            failed_step, later = plan[run.failed_at], plan[run.failed_at + 1 :]
        other = name != self.planner.name
        message = f"{name}'s plan: {run.message}" if other else run.message
        return Check(
            goal_text,
            variant,
            False,
            "executed",
            message,
            len(plan),
            _dt(t0),
            failed_step,
            run.unobserved,
            later,
            name,
            plan,
            init,
            run.failed_at,
            plans,
        )

    def log_run(self, kb: KnowledgeBase, record: GoalRecord, run: PlanRun) -> None:
        """Keep `run` (a plan of `kb` for `record`, executed) among `runs`."""
        self.runs.append((kb, record, run))
        if len(self.runs) > RUN_LOG:
            del self.runs[: len(self.runs) - RUN_LOG]

    def _note(self, key: tuple[str, str], digest: str) -> None:
        seen = self._digests.setdefault(key, [])
        if digest in seen:
            seen.remove(digest)
        seen.append(digest)

    def stamp(self, kb: KnowledgeBase) -> KnowledgeBase:
        """`kb` whose goal records carry, as `verified`, the digests of `kb`'s plans (its own
        planner's first, then the checkers') if this verifier saw them all reach the goal (a
        record keeps its own otherwise). Only digests of plans that reached the goal are
        written, so a stamp is never wrong; at worst it matches no future plan and the next
        re-check executes."""
        goals = []
        for record in kb.goals:
            digests = self._digests_for(kb, record)
            goals.append(replace(record, verified=" ".join(digests)) if digests else record)
        return replace(kb, goals=tuple(goals))

    def _digests_for(self, kb: KnowledgeBase, record: GoalRecord) -> list[str]:
        """The digests of `kb`'s plans for `record` (the robot's planner's, then the
        checkers'), if this verifier saw every one of them succeed; else none."""
        seen = self._digests.get(record.key)
        if not seen:
            return []
        got = self.plan(kb, record)
        if got is None:
            return []
        entry = self.pool.get(record.variant)
        work = kb.on_scene_objects(entry.scene_kb) if entry and entry.scene_kb else kb
        plans = [got[0]]
        if self.checkers:
            task = PlanningTask.from_kb(work, got[1], record.goal)
            plans += [p for _, p in self._plans(task) if p not in plans]
        out = []
        for plan in plans:
            digest = plan_digest(plan, plan_fingerprint(work, plan))
            if digest not in seen:
                return []
            if digest not in out:
                out.append(digest)
        return out

    def plan(
        self, kb: KnowledgeBase, record: GoalRecord
    ) -> tuple[tuple[tuple[str, ...], ...], frozenset[Atom]] | None:
        """(plan, the observed initial state it starts from) for `record` with `kb` in its
        variant's world, or None if there is none (no execution)."""
        try:
            entry = self.pool.get(record.variant)
        except Exception as exc:
            log.warning("cannot open variant %r: %s", record.variant, exc)
            return None
        if entry is None:
            return None
        work = kb.on_scene_objects(entry.scene_kb) if entry.scene_kb is not None else kb
        entry.world.restore(entry.initial_state)
        init = observe_state(
            entry.world, work, objects_for_goal(entry.world, work, record.goal, 1.0), self.volatile
        )
        result = self.planner.solve(PlanningTask.from_kb(work, init, record.goal), self.timeout_s)
        if not result.solved:
            return None
        return tuple(tuple(s) for s in result.plan), init

    def check_all(
        self,
        kb: KnowledgeBase,
        records: Sequence[GoalRecord],
        on_check: Callable[[Check], None] | None = None,
        stop_at_failure: bool = True,
    ) -> Verification:
        """Every record checked against `kb` (the first failure ends it, unless
        `stop_at_failure` is False)."""
        out = Verification()
        for record in records:
            check = self.check(kb, record)
            out.checks.append(check)
            if on_check is not None:
                on_check(check)
            if not check.ok and stop_at_failure:
                break
        return out


def _dt(t0: float) -> float:
    return time.perf_counter() - t0


@dataclass
class Decision:
    """Whether an extension is kept: the knowledge kept (None: rejected), the checks of it, the
    records dropped because they failed with the knowledge it was built on too (they were
    already lost, so the extension does not forget them), and whether the second candidate
    (a repair) was the one kept."""

    kb: KnowledgeBase | None
    checks: list[Check] = field(default_factory=list)
    dropped: list[GoalRecord] = field(default_factory=list)
    repaired: bool = False
    #: which of the candidates was kept
    index: int = 0
    #: how the kept one was made from it: repairs (an unobserved effect dropped, a broken
    #: goal's plan fixed) and refutations (narrowed to exclude another planner's bad plan)
    repairs: int = 0
    refutations: int = 0
    #: the first check that failed, of the first candidate (the one most like what was found):
    #: why a rejected extension was rejected
    first_failure: Check | None = None


def without_unobserved_effect(
    candidate: KnowledgeBase, base: KnowledgeBase, check: Check
) -> KnowledgeBase | None:
    """`candidate` without the effect `check` saw missing, on the meta-action of the failed
    step, and without it as a precondition of the new meta-actions the plan had after that
    step (learned in a chain, they took it from the first one's effect); None if `check` did
    not fail that way, or the failed action is not new in `candidate` (what `base` has stays as
    it was), or it would be left without effects.

    Before: `check.failed_step` ran every step of its meta-action, and `check.unobserved` (a
    ground effect of it) did not hold after. After: those literals are gone; the rest of the
    actions and the knowledge are unchanged."""
    if check.unobserved is None or check.failed_step is None:
        return None
    lost = check.unobserved
    meta = candidate.domain.meta_action(check.failed_step[0])
    if meta is None or base.domain.has_action(meta.name):
        return None
    bound = _bound(meta.action, check.failed_step)
    if bound is None:
        return None
    effects = tuple(e for e in meta.action.effects if e.substitute(bound) != lost)
    if len(effects) == len(meta.action.effects) or not effects:
        return None
    domain = _in_place(
        candidate.domain, replace(meta, action=replace(meta.action, effects=effects))
    )
    for step in check.later_steps:
        later = domain.meta_action(step[0])
        if later is None or base.domain.has_action(later.name):
            continue
        bound = _bound(later.action, step)
        if bound is None:
            continue
        pre = tuple(p for p in later.action.preconditions if p.substitute(bound) != lost)
        if len(pre) < len(later.action.preconditions):
            domain = _in_place(
                domain, replace(later, action=replace(later.action, preconditions=pre))
            )
    log.info("verification: %s no longer claims %s (not observed)", meta.name, lost)
    return replace(candidate, domain=domain)


def _in_place(domain: Domain, meta: MetaAction) -> Domain:
    """`domain` with `meta` in the place of the meta-action of its name."""
    metas = tuple(meta if m.name == meta.name else m for m in domain.meta_actions)
    return replace(domain, meta_actions=metas)


def _bound(action: Action, step: tuple[str, ...]) -> dict[str, str] | None:
    """`action`'s parameters bound to `step`'s arguments (None if they do not fit)."""
    try:
        return action.binding(step[1:])
    except ValueError:
        return None


def verify_extension(
    verifier: Verifier,
    base: KnowledgeBase,
    candidates: Sequence[KnowledgeBase],
    goal: GoalRecord,
    protected: Sequence[GoalRecord],
    on_check: Callable[[Check, str], None] | None = None,
    repair: Callable[[KnowledgeBase, GoalRecord], KnowledgeBase | None] | None = None,
    max_repairs: int = 3,
    refute: Callable[[KnowledgeBase, Check], KnowledgeBase | None] | None = None,
    max_refutations: int = 4,
) -> Decision:
    """The first of `candidates` (an extension of `base`, then its repairs) that reaches `goal`
    by planning and still reaches every `protected` goal; a protected goal that `base` fails
    as well (planned and executed, not a check that crashed) is dropped from the records
    instead of blocking. `on_check(check, role)` sees every check (`goal`, `recheck`, `base`).

    A candidate whose new meta-action ran all its steps but did not show one of its own (net)
    effects, not a literal of the goal checked, is checked again with that effect dropped
    (`without_unobserved_effect`): the model then claims only what execution showed.
    A candidate that breaks a protected goal `base` reaches is given to `repair` (if any),
    which may return a changed candidate (its new actions guarded, say); that one is checked
    in its place, up to `max_repairs` times. A plan of one of the verifier's other planners
    that fails (a counterexample: the robot's own plan works) goes to `refute`, which may
    return the candidate made to exclude it; up to `max_refutations` times, then the
    candidate is rejected. The decision's `index` is the candidate's place in `candidates`,
    `kb` what was kept (the repair, if one was)."""
    dropped: dict[tuple[str, str], GoalRecord] = {}
    last: list[Check] = []
    first_failure: Check | None = None
    attempts = [(n, c, 0, 0) for n, c in enumerate(candidates)]
    while attempts:
        n, candidate, repairs, refutations = attempts.pop(0)
        tried = _try_candidate(verifier, base, candidate, goal, protected, dropped, on_check)
        last = tried.checks
        if first_failure is None:
            first_failure = next((c for c in tried.checks if not c.ok), None)
        if tried.ok:
            kept = candidate
            if dropped:
                kept = replace(
                    candidate, goals=tuple(g for g in candidate.goals if g.key not in dropped)
                )
            return Decision(
                kept,
                tried.checks,
                list(dropped.values()),
                repaired=n > 0 or repairs > 0 or refutations > 0,
                index=n,
                repairs=repairs,
                refutations=refutations,
            )
        if tried.unobserved is not None and repairs < max_repairs:
            weaker = without_unobserved_effect(candidate, base, tried.unobserved)
            if weaker is not None:
                attempts.insert(0, (n, weaker, repairs + 1, refutations))
                continue
        if tried.counter is not None and refute is not None and refutations < max_refutations:
            narrower = refute(candidate, tried.counter)
            if narrower is not None:
                attempts.insert(0, (n, narrower, repairs, refutations + 1))
                continue
        if tried.broken is not None and repair is not None and repairs < max_repairs:
            fixed = repair(candidate, tried.broken)
            if fixed is not None:
                attempts.insert(0, (n, fixed, repairs + 1, refutations))
    return Decision(None, last, list(dropped.values()), first_failure=first_failure)


@dataclass(frozen=True)
class _Tried:
    """One candidate checked (`_try_candidate`): whether it is kept, its checks in order, and
    why not where it is not: the protected goal it broke (`base` reaches it), the check whose
    new meta-action's effect was unobserved, the check of another planner's failed plan."""

    ok: bool
    checks: list[Check]
    broken: GoalRecord | None = None
    unobserved: Check | None = None
    counter: Check | None = None


def _try_candidate(
    verifier: Verifier,
    base: KnowledgeBase,
    candidate: KnowledgeBase,
    goal: GoalRecord,
    protected: Sequence[GoalRecord],
    dropped: dict[tuple[str, str], GoalRecord],
    on_check: Callable[[Check, str], None] | None,
) -> _Tried:
    """`candidate` checked on `goal`, then (if it reaches it) on each `protected` goal not in
    `dropped`, up to the first failure. A protected goal `base` fails too is put in `dropped`
    (after: `dropped` has it) and the checks go on; `on_check` sees every check."""
    own = verifier.planner.name
    unobserved: Check | None = None
    counter: Check | None = None
    checks: list[Check] = []
    first = verifier.check(candidate, goal)
    checks.append(first)
    if on_check is not None:
        on_check(first, "goal")
    ok = first.ok
    if not ok and first.unobserved is not None and first.unobserved not in goal.goal:
        unobserved = first
    if not ok and first.planner and first.planner != own:
        counter = first
    for record in protected if ok else ():
        if record.key in dropped:
            continue
        check = verifier.check(candidate, record)
        checks.append(check)
        if on_check is not None:
            on_check(check, "recheck")
        if check.ok:
            continue
        if check.how == "error":  # a check that could not run verifies nothing
            return _Tried(False, checks, None, unobserved, counter)
        if check.unobserved is not None and check.unobserved not in record.goal:
            return _Tried(False, checks, None, check, counter)
        if check.planner and check.planner != own:
            return _Tried(False, checks, None, unobserved, check)
        before = verifier.check(base, record, own_only=True)
        if on_check is not None:
            on_check(before, "base")
        if before.ok or before.how == "error":
            return _Tried(False, checks, record if before.ok else None, unobserved, counter)
        log.warning("goal %s fails with the old knowledge too; its record is dropped", record)
        dropped[record.key] = record
    return _Tried(ok, checks, None, unobserved, counter)
