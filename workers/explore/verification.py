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


def _relevant(world: World, kb: KnowledgeBase, goal: Sequence[Literal], radius: float) -> list[str]:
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
    max_replans: int = 3,
) -> PlanRun:
    """Plan from the observed initial state and execute with verification. Before a step whose
    precondition on a `volatile` predicate (the scene's `in-reach`, which the domain cannot keep
    up to date as the robot moves) is false in the world, the rest is planned again from the
    state observed then, at most `max_replans` times.

    Before: any world state (the initial one is restored). After: the world where the
    execution stopped."""
    world.restore(initial_state)
    objects = _relevant(world, kb, goal, 1.0)
    # Without the volatile atoms: a plan that trusted `in-reach` of the start would grasp there
    # after walking away.
    init = observe_state(world, kb, objects, volatile)
    result = planner.solve(PlanningTask.from_kb(kb, init, goal), timeout_s)
    if not result.solved:
        return PlanRun("no_plan", message=result.message or result.status.value, init=init)
    first = tuple(tuple(s) for s in result.plan)
    world.restore(initial_state)
    done: list[tuple[str, ...]] = []
    todo = list(first)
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
                return PlanRun(
                    "failed_execution",
                    first,
                    tuple(done + todo),
                    f"no plan from step {len(done)}: {stale[0]} is false",
                    replans,
                    len(done),
                    init,
                )
            todo = [tuple(s) for s in again.plan]
            continue
        rep = execute_step(world, kb, step, index=len(done))
        if not rep.success:
            return PlanRun(
                "failed_execution",
                first,
                tuple(done + todo),
                f"step {len(done)} {' '.join(step)} failed: {rep.reason}",
                replans,
                len(done),
                init,
                rep.failed_effect if rep.net_effect else None,
            )
        done.append(step)
        todo.pop(0)
    if goal_holds(world, goal):
        return PlanRun("reached", first, tuple(done), "", replans, None, init)
    return PlanRun(
        "failed_execution",
        first,
        tuple(done),
        "plan executed but the goal does not hold",
        replans,
        len(done),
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

    def to_json(self) -> dict[str, object]:
        return {
            "goal": self.goal,
            "variant": self.variant,
            "ok": self.ok,
            "how": self.how,
            "message": self.message,
            "plan_length": self.plan_length,
            "time_s": round(self.time_s, 3),
        }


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


class Verifier:
    """Checks goals against knowledge by planning and executing, in the pool's worlds. A plan
    seen to succeed (in this verifier, or as a record's `verified` digest) is not executed
    again for the same goal while what it depends on is unchanged; `stamp` writes the digests
    of what this verifier saw succeed into a knowledge base's records."""

    def __init__(
        self,
        pool: WorldPool,
        planner: Planner,
        volatile: Sequence[str] = (),
        timeout_s: float = 30.0,
    ) -> None:
        self.pool = pool
        self.planner = planner
        self.volatile = tuple(volatile)
        self.timeout_s = timeout_s
        #: (goal key) -> (plan, fingerprint) that was executed successfully
        self._verified: dict[tuple[str, str], tuple[tuple[tuple[str, ...], ...], object]] = {}
        #: (goal key) -> digests of the plans executed successfully for it
        self._digests: dict[tuple[str, str], list[str]] = {}
        self.executions = 0
        self.cached = 0

    def check(self, kb: KnowledgeBase, record: GoalRecord, fresh: bool = False) -> Check:
        """Plan `record`'s goal with `kb` in its variant's world and execute the plan (unless
        the same plan with the same actions was seen to succeed, and not `fresh`). A crash is a
        failed check."""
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
        try:
            init_objects = _relevant(entry.world, work, record.goal, 1.0)
            entry.world.restore(entry.initial_state)
            init = observe_state(entry.world, work, init_objects, self.volatile)
            result = self.planner.solve(
                PlanningTask.from_kb(work, init, record.goal), self.timeout_s
            )
            if not result.solved:
                msg = result.message or result.status.value
                return Check(goal_text, variant, False, "executed", f"no plan: {msg}", 0, _dt(t0))
            plan = tuple(tuple(s) for s in result.plan)
            known = self._verified.get(record.key)
            fingerprint = plan_fingerprint(work, plan)
            digest = plan_digest(plan, fingerprint)
            seen = (known is not None and known == (plan, fingerprint)) or (
                bool(record.verified) and record.verified == digest
            )
            if not fresh and seen:
                self.cached += 1
                self._note(record.key, digest)
                return Check(goal_text, variant, True, "cached", "", len(plan), _dt(t0))
            self.executions += 1
            run = plan_and_execute(
                work,
                entry.world,
                record.goal,
                self.planner,
                entry.initial_state,
                self.volatile,
                self.timeout_s,
            )
        except Exception as exc:
            log.exception("re-check of %s crashed", record)
            return Check(goal_text, variant, False, "error", f"{type(exc).__name__}: {exc}")
        finally:
            try:
                entry.world.restore(entry.initial_state)
            except Exception:  # the next use restores again
                log.debug("could not restore after a re-check", exc_info=True)
        if run.reached and run.replans == 0 and run.plan == plan:
            self._verified[record.key] = (plan, fingerprint)
            self._note(record.key, digest)
        failed_step: tuple[str, ...] | None = None
        later: tuple[tuple[str, ...], ...] = ()
        if run.unobserved is not None and run.failed_at is not None:
            failed_step, later = run.steps[run.failed_at], run.steps[run.failed_at + 1 :]
        return Check(
            goal_text,
            variant,
            run.reached,
            "executed",
            run.message,
            len(run.steps),
            _dt(t0),
            failed_step,
            run.unobserved,
            later,
        )

    def _note(self, key: tuple[str, str], digest: str) -> None:
        seen = self._digests.setdefault(key, [])
        if digest in seen:
            seen.remove(digest)
        seen.append(digest)

    def stamp(self, kb: KnowledgeBase) -> KnowledgeBase:
        """`kb` whose goal records carry, as `verified`, the digest of a plan this verifier
        saw reach them with `kb` (a record keeps its own if none of `kb`'s plans was seen).
        Only digests of plans that reached the goal are written, so a stamp is never wrong;
        at worst it matches no future plan and the next re-check executes."""
        goals = []
        for record in kb.goals:
            digest = self._digest_for(kb, record)
            goals.append(replace(record, verified=digest) if digest else record)
        return replace(kb, goals=tuple(goals))

    def _digest_for(self, kb: KnowledgeBase, record: GoalRecord) -> str:
        """The digest of `kb`'s plan for `record` if this verifier saw that plan succeed."""
        seen = self._digests.get(record.key)
        if not seen:
            return ""
        got = self.plan(kb, record)
        if got is None:
            return ""
        entry = self.pool.get(record.variant)
        work = kb.on_scene_objects(entry.scene_kb) if entry and entry.scene_kb else kb
        digest = plan_digest(got[0], plan_fingerprint(work, got[0]))
        return digest if digest in seen else ""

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
            entry.world, work, _relevant(entry.world, work, record.goal, 1.0), self.volatile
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
    in its place, up to `max_repairs` times. The decision's `index` is the candidate's place
    in `candidates`, `kb` what was kept (the repair, if one was)."""
    dropped: dict[tuple[str, str], GoalRecord] = {}
    last: list[Check] = []
    first_failure: Check | None = None
    attempts = [(n, c, 0) for n, c in enumerate(candidates)]
    while attempts:
        n, candidate, repairs = attempts.pop(0)
        broken: GoalRecord | None = None
        unobserved: Check | None = None
        checks: list[Check] = []
        first = verifier.check(candidate, goal)
        checks.append(first)
        if on_check is not None:
            on_check(first, "goal")
        ok = first.ok
        if not ok and first.unobserved is not None and first.unobserved not in goal.goal:
            unobserved = first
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
                ok = False
                break
            if check.unobserved is not None and check.unobserved not in record.goal:
                ok, unobserved = False, check
                break
            before = verifier.check(base, record)
            if on_check is not None:
                on_check(before, "base")
            if before.ok or before.how == "error":
                ok = False
                broken = record if before.ok else None
                break
            log.warning("goal %s fails with the old knowledge too; its record is dropped", record)
            dropped[record.key] = record
        last = checks
        if first_failure is None:
            first_failure = next((c for c in checks if not c.ok), None)
        if ok:
            kept = candidate
            if dropped:
                kept = replace(
                    candidate, goals=tuple(g for g in candidate.goals if g.key not in dropped)
                )
            return Decision(
                kept, checks, list(dropped.values()), repaired=n > 0 or repairs > 0, index=n
            )
        if unobserved is not None and repairs < max_repairs:
            weaker = without_unobserved_effect(candidate, base, unobserved)
            if weaker is not None:
                attempts.insert(0, (n, weaker, repairs + 1))
                continue
        if broken is not None and repair is not None and repairs < max_repairs:
            fixed = repair(candidate, broken)
            if fixed is not None:
                attempts.insert(0, (n, fixed, repairs + 1))
    return Decision(None, last, list(dropped.values()), first_failure=first_failure)
