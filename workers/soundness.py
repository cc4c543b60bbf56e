"""Soundness of a stored version: goals it claims to reach, planned by several planners, every
distinct plan executed.

A version is a sound model if every plan any planner finds with it executes. Before a version
is committed, its verifier checks that for the goals it must reach (`Verifier.check`); after,
`certify` (the `certify` job) samples goals from the version's own language, beyond those it
was checked on:

- each meta-action's sibling goals (`practice.sibling_goals`: its positive effects with other
  objects of the kinds it was learned with, the cube's part played by the duck), in the base
  scene;
- the goals the version records, and conjunctions of two of them (same variant).

Each goal is planned from the observed initial state by the robot's planner and the checkers;
a goal no planner plans is one the version does not claim (`sampled` but not `planned`). Each
distinct plan is executed in the simulation; the report counts per planner the goals it
planned and the plans that reached the goal, and lists every failure.
"""

from __future__ import annotations

import itertools
import logging
import random
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

from domains_store.model import GoalRecord, KnowledgeBase, Literal
from scenarios.vocabulary import SceneVocabulary
from workers.explore.observation import observe_state
from workers.explore.verification import (
    Branches,
    WorldPool,
    branch_points,
    execute_from,
    objects_for_goal,
    plan_digest,
    plan_fingerprint,
)
from workers.planning.base import Planner, PlanningTask
from workers.practice import sibling_goals
from workers.world import World

log = logging.getLogger(__name__)

#: goals a certification samples unless told otherwise
DEFAULT_SAMPLES = 12


@dataclass(frozen=True)
class PlanTry:
    """One planner's answer for one goal and, if it planned, how its plan ran."""

    planner: str
    planned: bool
    ok: bool = False
    #: executed now (False: the same plan ran before, for this goal, or another planner's)
    executed: bool = False
    steps: int = 0
    message: str = ""


@dataclass
class GoalAudit:
    """A sampled goal and every planner's try."""

    goal: GoalRecord
    source: str
    tries: list[PlanTry] = field(default_factory=list)
    #: the plans executed (`verification.PlanRun`s), for the evidence of learned actions
    runs: list[Any] = field(default_factory=list)

    @property
    def planned(self) -> bool:
        return any(t.planned for t in self.tries)

    @property
    def ok(self) -> bool:
        return all(t.ok for t in self.tries if t.planned)


@dataclass
class SoundnessReport:
    """What a certification found (`to_json` is what is stored with the version)."""

    audits: list[GoalAudit] = field(default_factory=list)
    planners: tuple[str, ...] = ()
    time_s: float = 0.0

    def to_json(self) -> dict[str, Any]:
        by_planner: dict[str, dict[str, int]] = {
            p: {"planned": 0, "executed_ok": 0} for p in self.planners
        }
        plans = ok = 0
        failures: list[dict[str, Any]] = []
        for a in self.audits:
            for t in a.tries:
                if not t.planned:
                    continue
                row = by_planner.setdefault(t.planner, {"planned": 0, "executed_ok": 0})
                row["planned"] += 1
                row["executed_ok"] += int(t.ok)
                plans += 1
                ok += int(t.ok)
                if not t.ok:
                    failures.append(
                        {"goal": str(a.goal), "planner": t.planner, "message": t.message}
                    )
        return {
            "sampled": len(self.audits),
            "planned": sum(a.planned for a in self.audits),
            "plans": plans,
            "executed_ok": ok,
            "sound": not failures,
            "by_planner": by_planner,
            "failures": failures,
            "goals": [
                {"goal": str(a.goal), "source": a.source, "planned": a.planned, "ok": a.ok}
                for a in self.audits
            ],
            "time_s": round(self.time_s, 3),
        }


def effect_goals(
    kb: KnowledgeBase,
    world: World,
    scene_types: frozenset[str],
    vocabulary: SceneVocabulary,
    init: frozenset[Any] = frozenset(),
) -> list[tuple[Literal, ...]]:
    """The sibling goals of every meta-action of `kb` (`practice.sibling_goals`: its effects
    with other objects of the kinds it was learned with), each once, sorted."""
    out: set[tuple[Literal, ...]] = set()
    for meta in kb.domain.meta_actions:
        out.update(sibling_goals(kb, world, meta.name, vocabulary, scene_types, init))
    return sorted(out)


def compatible(a: Sequence[Literal], b: Sequence[Literal]) -> bool:
    """True if goals `a` and `b` may hold together as far as their words tell: no literal of
    one is the other's negation, and no object is the last term (what is put somewhere) of a
    literal of each (the cube on the cupboard and in container1 are two places for one cube)."""
    atoms = {(lit.atom, lit.positive) for lit in a}
    if any((lit.atom, not lit.positive) in atoms for lit in b):
        return False
    moved_a = {lit.atom.args[-1] for lit in a if lit.positive and lit.atom.args}
    moved_b = {lit.atom.args[-1] for lit in b if lit.positive and lit.atom.args}
    return moved_a.isdisjoint(moved_b)


def sample_goals(
    kb: KnowledgeBase,
    world: World,
    scene_types: frozenset[str],
    vocabulary: SceneVocabulary,
    samples: int,
    seed: int,
    init: frozenset[Any] = frozenset(),
) -> list[tuple[GoalRecord, str]]:
    """Up to `samples` goals (with where each came from: `recorded`, `effect`, `conjunction`):
    the recorded goals first (at most a third of the samples), then effect goals and
    conjunctions of two recorded goals of one variant, alternately, each drawn with `seed`."""
    rng = random.Random(seed)
    recorded = list(kb.goals)
    rng.shuffle(recorded)
    picked: list[tuple[GoalRecord, str]] = [
        (GoalRecord(r.goal, r.variant, r.how, r.verified), "recorded")
        for r in recorded[: max(1, samples // 3)]
    ]
    known = {r.key for r in kb.goals}
    effects = [GoalRecord(g) for g in effect_goals(kb, world, scene_types, vocabulary, init)]
    effects = [g for g in effects if g.key not in known]
    rng.shuffle(effects)
    pairs = [
        GoalRecord(a.goal + tuple(x for x in b.goal if x not in a.goal), a.variant)
        for a, b in itertools.combinations(kb.goals, 2)
        if a.variant == b.variant and compatible(a.goal, b.goal)
    ]
    rng.shuffle(pairs)
    pools = [effects, pairs]
    turn = 0
    while len(picked) < samples and any(pools):
        pool = pools[turn % 2]
        turn += 1
        if pool:
            g = pool.pop()
            picked.append((g, "effect" if pool is effects else "conjunction"))
    return picked[:samples]


def audit_goal(
    pool: WorldPool,
    kb: KnowledgeBase,
    record: GoalRecord,
    planners: Sequence[Planner],
    volatile: Sequence[str],
    timeout_s: float = 10.0,
    source: str = "",
) -> GoalAudit:
    """Plan `record`'s goal with each of `planners` from its variant's observed initial state and
    execute every distinct plan (a plan a record's `verified` digests name is known to work and
    is not executed again). Before and after: the variant's world in its initial state."""
    out = GoalAudit(record, source)
    entry = pool.get(record.variant)
    if entry is None:
        out.tries = [PlanTry(p.name, False, message="no world") for p in planners]
        return out
    work = kb.on_scene_objects(entry.scene_kb) if entry.scene_kb is not None else kb
    entry.world.restore(entry.initial_state)
    init = observe_state(
        entry.world, work, objects_for_goal(entry.world, work, record.goal, 1.0), volatile
    )
    task = PlanningTask.from_kb(work, init, record.goal)
    found: list[tuple[str, tuple[tuple[str, ...], ...] | None, str]] = []
    for planner in planners:
        result = planner.solve(task, timeout_s)
        plan = tuple(tuple(s) for s in result.plan) if result.solved else None
        found.append((planner.name, plan, result.message or result.status.value))
    branches: Branches = branch_points([p for _, p, _ in found if p is not None])
    done: dict[str, tuple[bool, str]] = {d: (True, "") for d in record.verified_digests}
    try:
        for name, plan, why in found:
            if plan is None:
                out.tries.append(PlanTry(name, False, message=why))
                continue
            digest = plan_digest(plan, plan_fingerprint(work, plan))
            if digest in done:
                ok, message = done[digest]
                out.tries.append(PlanTry(name, True, ok, False, len(plan), message))
                continue
            run = execute_from(
                work, entry.world, record.goal, plan, entry.initial_state, init, branches
            )
            done[digest] = (run.reached, run.message)
            out.runs.append(run)
            out.tries.append(PlanTry(name, True, run.reached, True, len(plan), run.message))
    finally:
        entry.world.restore(entry.initial_state)
        for sid in branches.saved.values():
            entry.world.free(sid)
    return out


def certify(
    kb: KnowledgeBase,
    pool: WorldPool,
    planners: Sequence[Planner],
    volatile: Sequence[str],
    vocabulary: SceneVocabulary,
    scene_types: frozenset[str],
    *,
    samples: int = DEFAULT_SAMPLES,
    seed: int = 0,
    on_goal: Callable[[GoalAudit], None] | None = None,
    should_stop: Callable[[], bool] | None = None,
) -> SoundnessReport:
    """The soundness report of `kb`: `samples` goals sampled from it (`sample_goals`), each
    audited with `planners` (the robot's own first) in the pool's worlds."""
    t0 = time.perf_counter()
    base = pool.get("")
    if base is None:
        raise ValueError("certify needs the base scene's world")
    work = kb.on_scene_objects(base.scene_kb) if base.scene_kb is not None else kb
    base.world.restore(base.initial_state)
    names = sorted(o for o, _ in work.all_objects())
    init = observe_state(base.world, work, names, volatile)
    report = SoundnessReport(planners=tuple(p.name for p in planners))
    picked = sample_goals(work, base.world, scene_types, vocabulary, samples, seed, init)
    for record, source in picked:
        if should_stop is not None and should_stop():
            break
        audit = audit_goal(pool, kb, record, planners, volatile, source=source)
        report.audits.append(audit)
        if on_goal is not None:
            on_goal(audit)
    report.time_s = time.perf_counter() - t0
    return report
