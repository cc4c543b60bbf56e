"""`metaskill bench transfer`: does what was learned carry over to other objects and to goals
composed of learned ones, by planning alone, before and after practice?

1. One knowledge base is carried through a curriculum (default: the scenario table, as
   `bench lifelong`'s first pass).
2. The held-out set: the sibling goals of every learned meta-action (`workers.practice`:
   its effects with other objects of the same kind and a like size), none the curriculum
   asked, in the base scene; and the conjunctions of two base-scene goals of the curriculum.
3. Each is tried by planning alone (plan from the initial state, execute, the goal holds)
   with the curriculum's knowledge; a conjunction planning does not reach is then explored
   with `conjunction_budget_s` (learned within it, or not).
4. Practice: every meta-action's siblings explored with `practice_s` per action.
5. Each held-out goal is tried by planning alone again, with the knowledge after practice.
With `separate`, each sibling is also explored alone from the curriculum's knowledge, for the
time that would take without practice.
"""

from __future__ import annotations

import itertools
import logging
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from domains_store.model import Atom, GoalRecord, KnowledgeBase, Literal
from domains_store.outcomes import JobOutcome
from workers.bench.lifelong import BenchTools, CurriculumGoal, run_lifelong

if TYPE_CHECKING:
    from scenarios.vocabulary import SceneVocabulary
    from workers.explore.api import GoalOutcome
    from workers.explore.verification import Verifier
    from workers.practice import PracticeReport

log = logging.getLogger(__name__)


def _text(goal: Sequence[Literal]) -> str:
    return " ".join(str(g) for g in goal)


@dataclass(frozen=True)
class _Bench(BenchTools):
    """The base scene a transfer run tries goals in: its world in its initial state (a saved
    state), the scene's knowledge, one planner, the checkers and the verifier over them, and
    how a goal is explored (`method`, `seed`, `clock` read by `now`)."""

    world: Any
    initial: int
    scene_kb: KnowledgeBase
    verifier: Verifier
    volatile: Sequence[str]
    now: Callable[[], float]
    method: str
    seed: int
    clock: str

    def by_planning(
        self,
        knowledge: KnowledgeBase,
        goal: tuple[Literal, ...],
        stage: str,
        missed: dict[tuple[str, str], str],
    ) -> bool:
        """Whether planning with `knowledge` from the initial state, then executing, reaches
        `goal`; where not, why is put in `missed` under (stage, goal). The world is left in
        the initial state."""
        from workers.explore.verification import plan_and_execute

        run = plan_and_execute(
            knowledge.on_scene_objects(self.scene_kb),
            self.world,
            goal,
            self.planner,
            self.initial,
            self.volatile,
        )
        self.world.restore(self.initial)
        if not run.reached:
            missed[(stage, _text(goal))] = run.message or run.outcome
        return run.reached

    def explore(
        self, kb: KnowledgeBase, goal: tuple[Literal, ...], budget_s: float, shared: bool
    ) -> tuple[GoalOutcome, float]:
        """(the outcome, the time it took on the clock): `goal` explored from the initial state
        with `kb` for `budget_s`, checked by the bench's verifier if `shared`, else by one of
        its own (made on the clock)."""
        from workers.explore.api import GoalRequest, run_goal
        from workers.explore.verification import Verifier

        t0 = self.now()
        verifier = self.verifier
        if not shared:
            verifier = Verifier(self.pool, self.planner, self.volatile, checkers=self.checkers)
        out = run_goal(
            kb,
            self.world,
            GoalRequest(goal, method=self.method, budget_s=budget_s, seed=self.seed,
                        clock=self.clock),
            planner=self.planner,
            verifier=verifier,
            initial_state=self.initial,
            scene_kb=self.scene_kb,
        )  # fmt: skip
        return out, round(self.now() - t0, 3)


def _open_bench(scene: str, kb: KnowledgeBase, method: str, seed: int, clock: str) -> _Bench:
    """The bench of `scene`'s base world (opened first), then the planner, the checkers and a
    verifier of `kb`'s volatile predicates. The caller closes it."""
    from workers.explore.context import clock_named
    from workers.explore.scene_info import volatile_predicates
    from workers.explore.verification import Verifier, WorldPool
    from workers.planning import make_checkers, make_planner
    from workers.worlds import open_scene

    def opener(variant: str) -> tuple[Any, KnowledgeBase]:
        return open_scene(scene, variant or None, seed, pictures=False)

    pool = WorldPool(opener)
    entry = pool.get("")
    assert entry is not None and entry.scene_kb is not None
    planner = make_planner()
    checkers = make_checkers()
    volatile = volatile_predicates(kb)
    verifier = Verifier(pool, planner, volatile, checkers=checkers)
    return _Bench(
        pool=pool, planner=planner, checkers=checkers, world=entry.world,
        initial=entry.initial_state, scene_kb=entry.scene_kb, verifier=verifier,
        volatile=volatile, now=clock_named(clock), method=method, seed=seed, clock=clock,
    )  # fmt: skip


def _held_out(
    kb: KnowledgeBase,
    work: KnowledgeBase,
    world: Any,
    init: frozenset[Atom],
    curriculum: Sequence[CurriculumGoal],
    vocabulary: SceneVocabulary,
    scene_types: frozenset[str],
    max_conjunctions: int,
) -> tuple[list[tuple[Literal, ...]], list[tuple[Literal, ...]]]:
    """(siblings, conjunctions): the sibling goals of each of `kb`'s meta-actions in order,
    once each and none the curriculum asked; the compatible pairs of the curriculum's
    base-scene goals joined, the first `max_conjunctions`."""
    from workers.practice import sibling_goals
    from workers.soundness import compatible

    asked = {c.text for c in curriculum}
    siblings: list[tuple[Literal, ...]] = []
    for meta in kb.domain.meta_actions:
        for goal in sibling_goals(work, world, meta.name, vocabulary, scene_types, init):
            if _text(goal) not in asked and goal not in siblings:
                siblings.append(goal)
    base = [c for c in curriculum if not c.variant]
    conjunctions = [
        a.goal + tuple(x for x in b.goal if x not in a.goal)
        for a, b in itertools.combinations(base, 2)
        if compatible(a.goal, b.goal)
    ][:max_conjunctions]
    return siblings, conjunctions


def _tried(
    bench: _Bench,
    knowledge: KnowledgeBase,
    goals: Sequence[tuple[Literal, ...]],
    stage: str,
    missed: dict[tuple[str, str], str],
) -> dict[str, bool]:
    """Each of `goals` by its text: reached by planning alone with `knowledge`
    (`_Bench.by_planning`, in order)."""
    return {_text(g): bench.by_planning(knowledge, g, stage, missed) for g in goals}


@dataclass(frozen=True)
class _Measured:
    """What a transfer run measured after the curriculum: the held-out goals, which planning
    reached before and after practice (by goal text), why it missed where it did, what
    exploring the conjunctions and (with `separate`) the siblings alone gave, and the
    practice's report and time."""

    siblings: list[tuple[Literal, ...]]
    conjunctions: list[tuple[Literal, ...]]
    before: dict[str, bool]
    conj_before: dict[str, bool]
    conj_learned: dict[str, dict[str, Any]]
    alone: dict[str, dict[str, Any]]
    practice: PracticeReport
    practice_s: float
    after: dict[str, bool]
    conj_after: dict[str, bool]
    missed: dict[tuple[str, str], str]


def run_transfer(
    scene: str,
    curriculum: Sequence[CurriculumGoal],
    *,
    practice_s: float = 120.0,
    method: str = "OFL",
    budget_s: float = 300.0,
    conjunction_budget_s: float = 60.0,
    max_conjunctions: int = 12,
    seed: int = 0,
    clock: str = "work",
    separate: bool = False,
    on_row: Callable[[dict[str, Any]], None] | None = None,
) -> dict[str, Any]:
    """The transfer report (see the module docstring); `on_row` sees each measured goal."""
    t_all = time.perf_counter()

    def row(**data: Any) -> None:
        if on_row is not None:
            on_row(data)

    lifelong = run_lifelong(
        scene, curriculum, passes=0, method=method, budget_s=budget_s, seed=seed, clock=clock
    )
    kb: KnowledgeBase = lifelong["final_kb"]
    row(stage="curriculum", learned=lifelong["learned"], goals=lifelong["goals"])
    bench = _open_bench(scene, kb, method, seed, clock)
    try:
        m = _measure(
            bench, scene, kb, curriculum, row,
            practice_s=practice_s, conjunction_budget_s=conjunction_budget_s,
            max_conjunctions=max_conjunctions, separate=separate,
        )  # fmt: skip
    finally:
        bench.close()
    practised = m.practice.kb
    return {
        "scene": scene,
        "curriculum": len(curriculum),
        "learned": lifelong["learned"],
        "siblings": len(m.siblings),
        "siblings_by_planning_before": sum(m.before.values()),
        "siblings_by_planning_after": sum(m.after.values()),
        "conjunctions": len(m.conjunctions),
        "conjunctions_by_planning": sum(m.conj_before.values()),
        "conjunctions_by_planning_after": sum(m.conj_after.values()),
        "conjunctions_learned_within_budget": _within(m.conj_learned, conjunction_budget_s),
        "conjunction_budget_s": conjunction_budget_s,
        "practice_s": round(m.practice_s, 3),
        "practice_by_action": {p.action: round(p.time_s, 3) for p in m.practice.actions},
        "practice": m.practice.to_json(),
        **_separate_totals(m.alone, separate),
        "versions": 1 + int(lifelong["learned"]) + int(m.practice.changed),
        "clock": clock,
        "wall_s": round(time.perf_counter() - t_all, 3),
        "goals": {
            "siblings": _goal_rows(m.before, m.after, m.missed, m.alone),
            "conjunctions": _goal_rows(m.conj_before, m.conj_after, m.missed, m.conj_learned),
        },
        "final_kb": practised,
        "records": [str(r) for r in practised.goals],
        "recorded_before": [str(GoalRecord(r.goal, r.variant)) for r in kb.goals],
    }


def _measure(
    bench: _Bench,
    scene: str,
    kb: KnowledgeBase,
    curriculum: Sequence[CurriculumGoal],
    row: Callable[..., None],
    *,
    practice_s: float,
    conjunction_budget_s: float,
    max_conjunctions: int,
    separate: bool,
) -> _Measured:
    """Steps 2 to 5 of the module docstring with the curriculum's knowledge `kb`, in order:
    the held-out goals, each tried by planning, the conjunctions planning missed explored (and
    with `separate`, the siblings alone), practice, each tried by planning again. `row` sees
    each measurement as it is made; the world is left in the initial state."""
    from scenarios.knowledge import scene_kb
    from workers.explore.observation import observe_state
    from workers.explore.scene_info import scene_vocabulary

    world = bench.world
    vocabulary = scene_vocabulary(kb)
    scene_types = frozenset(t.name for t in scene_kb(scene).domain.types)
    work = kb.on_scene_objects(bench.scene_kb)
    init = observe_state(world, work, sorted(o for o, _ in work.all_objects()), bench.volatile)
    siblings, conjunctions = _held_out(
        kb, work, world, init, curriculum, vocabulary, scene_types, max_conjunctions
    )
    #: why planning missed a goal, by stage and goal (no plan, or the step that failed)
    missed: dict[tuple[str, str], str] = {}
    before = _tried(bench, kb, siblings, "before", missed)
    conj_before = _tried(bench, kb, conjunctions, "before", missed)
    _rows(row, "sibling-before", before)
    _rows(row, "conjunction-before", conj_before)
    conj_learned = _explore_missed(
        bench, kb, conjunctions, conj_before, conjunction_budget_s, "conjunction-explored", row
    )
    alone: dict[str, dict[str, Any]] = {}
    if separate:
        alone = _explore_missed(bench, kb, siblings, before, practice_s, "sibling-alone", row)
    t0 = bench.now()
    report_p = _practise_all(bench, kb, vocabulary, scene_types, practice_s, init, row)
    practice_total = bench.now() - t0
    after = _tried(bench, report_p.kb, siblings, "after", missed)
    conj_after = _tried(bench, report_p.kb, conjunctions, "after", missed)
    _rows(row, "sibling-after", after)
    _rows(row, "conjunction-after", conj_after)
    return _Measured(
        siblings, conjunctions, before, conj_before, conj_learned, alone, report_p,
        practice_total, after, conj_after, missed,
    )  # fmt: skip


def _within(conj_learned: dict[str, dict[str, Any]], budget_s: float) -> int:
    """How many of the explored conjunctions were learned within `budget_s`."""
    return sum(
        1
        for v in conj_learned.values()
        if v["status"] == JobOutcome.LEARNED and v["time_s"] <= budget_s
    )


def _rows(row: Callable[..., None], stage: str, results: dict[str, bool]) -> None:
    """After: `row` has seen each of `results` (goal: reached by planning) at `stage`."""
    for g, ok in results.items():
        row(stage=stage, goal=g, by_planning=ok)


def _explore_missed(
    bench: _Bench,
    kb: KnowledgeBase,
    goals: Sequence[tuple[Literal, ...]],
    reached: dict[str, bool],
    budget_s: float,
    stage: str,
    row: Callable[..., None],
) -> dict[str, dict[str, Any]]:
    """(status, time; for a conjunction, the message) by goal of each of `goals` planning did
    not reach (`reached`), explored from `kb` for `budget_s`: a conjunction with the bench's
    verifier, a sibling alone with one of its own. `row` sees each at `stage`."""
    conjunction = stage == "conjunction-explored"
    out: dict[str, dict[str, Any]] = {}
    for goal in goals:
        text = _text(goal)
        if reached[text]:
            continue
        got, time_s = bench.explore(kb, goal, budget_s, shared=conjunction)
        out[text] = {"status": got.status, "time_s": time_s}
        if conjunction:
            out[text]["message"] = got.message
        row(stage=stage, goal=text, **out[text])
    return out


def _practise_all(
    bench: _Bench,
    kb: KnowledgeBase,
    vocabulary: SceneVocabulary,
    scene_types: frozenset[str],
    practice_s: float,
    init: frozenset[Atom],
    row: Callable[..., None],
) -> PracticeReport:
    """Every meta-action of `kb` practised (`workers.practice.practise`) for `practice_s`
    each, with the bench's verifier; `row` sees each goal practised."""
    from workers.practice import practise

    return practise(
        kb,
        bench.world,
        bench.initial,
        [m.name for m in kb.domain.meta_actions],
        vocabulary=vocabulary,
        scene_types=scene_types,
        budget_s=practice_s,
        planner=bench.planner,
        verifier=bench.verifier,
        method=bench.method,
        seed=bench.seed,
        clock=bench.clock,
        scene_kb=bench.scene_kb,
        init=init,
        on_goal=lambda a, g, o: row(stage="practice", action=a, goal=g, outcome=o),
    )


def _separate_totals(alone: dict[str, dict[str, Any]], separate: bool) -> dict[str, Any]:
    """`separate_s` and `separate_learned` over the siblings explored alone (None without
    `separate`)."""
    return {
        "separate_s": round(sum(v["time_s"] for v in alone.values()), 3) if separate else None,
        "separate_learned": sum(v["status"] == JobOutcome.LEARNED for v in alone.values())
        if separate
        else None,
    }


def _goal_rows(
    before: dict[str, bool],
    after: dict[str, bool],
    missed: dict[tuple[str, str], str],
    explored: dict[str, dict[str, Any]],
) -> list[dict[str, Any]]:
    """Per goal of `before` in order: reached by planning before and after, why not
    (`_why`) and what exploring it gave, if it was explored."""
    return [
        {
            "goal": g,
            "before": before[g],
            "after": after[g],
            **_why(missed, g),
            **explored.get(g, {}),
        }
        for g in before
    ]


def _why(missed: dict[tuple[str, str], str], goal: str) -> dict[str, str]:
    """`why_before` / `why_after`: what planning missed `goal` on, where it did."""
    return {
        f"why_{stage}": missed[(stage, goal)]
        for stage in ("before", "after")
        if (stage, goal) in missed
    }
