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
from typing import Any

from domains_store.model import GoalRecord, KnowledgeBase, Literal
from domains_store.outcomes import JobOutcome
from workers.bench.lifelong import CurriculumGoal, run_lifelong

log = logging.getLogger(__name__)


def _text(goal: Sequence[Literal]) -> str:
    return " ".join(str(g) for g in goal)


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
    from scenarios.knowledge import scene_kb
    from workers.explore.api import GoalRequest, run_goal
    from workers.explore.context import clock_named
    from workers.explore.observation import observe_state
    from workers.explore.scene_info import scene_vocabulary, volatile_predicates
    from workers.explore.verification import Verifier, WorldPool, plan_and_execute
    from workers.planning import make_checkers, make_planner
    from workers.practice import practise, sibling_goals
    from workers.soundness import compatible
    from workers.worlds import open_scene

    now = clock_named(clock)
    t_all = time.perf_counter()

    def row(**data: Any) -> None:
        if on_row is not None:
            on_row(data)

    lifelong = run_lifelong(
        scene, curriculum, passes=0, method=method, budget_s=budget_s, seed=seed, clock=clock
    )
    kb: KnowledgeBase = lifelong["final_kb"]
    row(stage="curriculum", learned=lifelong["learned"], goals=lifelong["goals"])

    def opener(variant: str) -> tuple[Any, KnowledgeBase]:
        return open_scene(scene, variant or None, seed, pictures=False)

    pool = WorldPool(opener)
    entry = pool.get("")
    assert entry is not None and entry.scene_kb is not None
    world, initial, skb = entry.world, entry.initial_state, entry.scene_kb
    planner = make_planner()
    checkers = make_checkers()
    volatile = volatile_predicates(kb)
    vocabulary = scene_vocabulary(kb)
    scene_types = frozenset(t.name for t in scene_kb(scene).domain.types)
    verifier = Verifier(pool, planner, volatile, checkers=checkers)
    try:
        work = kb.on_scene_objects(skb)
        init = observe_state(world, work, sorted(o for o, _ in work.all_objects()), volatile)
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

        #: why planning missed a goal, by stage and goal (no plan, or the step that failed)
        missed: dict[tuple[str, str], str] = {}

        def by_planning(knowledge: KnowledgeBase, goal: tuple[Literal, ...], stage: str) -> bool:
            run = plan_and_execute(
                knowledge.on_scene_objects(skb), world, goal, planner, initial, volatile
            )
            world.restore(initial)
            if not run.reached:
                missed[(stage, _text(goal))] = run.message or run.outcome
            return run.reached

        before = {_text(g): by_planning(kb, g, "before") for g in siblings}
        conj_before = {_text(g): by_planning(kb, g, "before") for g in conjunctions}
        for g, ok in before.items():
            row(stage="sibling-before", goal=g, by_planning=ok)
        for g, ok in conj_before.items():
            row(stage="conjunction-before", goal=g, by_planning=ok)
        conj_learned: dict[str, dict[str, Any]] = {}
        for goal in conjunctions:
            text = _text(goal)
            if conj_before[text]:
                continue
            t0 = now()
            out = run_goal(
                kb,
                world,
                GoalRequest(goal, method=method, budget_s=conjunction_budget_s, seed=seed,
                            clock=clock),
                planner=planner,
                verifier=verifier,
                initial_state=initial,
                scene_kb=skb,
            )  # fmt: skip
            conj_learned[text] = {
                "status": out.status,
                "time_s": round(now() - t0, 3),
                "message": out.message,
            }
            row(stage="conjunction-explored", goal=text, **conj_learned[text])
        alone: dict[str, dict[str, Any]] = {}
        if separate:
            for goal in siblings:
                text = _text(goal)
                if before[text]:
                    continue
                t0 = now()
                out = run_goal(
                    kb,
                    world,
                    GoalRequest(goal, method=method, budget_s=practice_s, seed=seed, clock=clock),
                    planner=planner,
                    verifier=Verifier(pool, planner, volatile, checkers=checkers),
                    initial_state=initial,
                    scene_kb=skb,
                )
                alone[text] = {"status": out.status, "time_s": round(now() - t0, 3)}
                row(stage="sibling-alone", goal=text, **alone[text])
        t0 = now()
        report_p = practise(
            kb,
            world,
            initial,
            [m.name for m in kb.domain.meta_actions],
            vocabulary=vocabulary,
            scene_types=scene_types,
            budget_s=practice_s,
            planner=planner,
            verifier=verifier,
            method=method,
            seed=seed,
            clock=clock,
            scene_kb=skb,
            init=init,
            on_goal=lambda a, g, o: row(stage="practice", action=a, goal=g, outcome=o),
        )
        practice_total = now() - t0
        practised = report_p.kb
        after = {_text(g): by_planning(practised, g, "after") for g in siblings}
        conj_after = {_text(g): by_planning(practised, g, "after") for g in conjunctions}
        for g, ok in after.items():
            row(stage="sibling-after", goal=g, by_planning=ok)
        for g, ok in conj_after.items():
            row(stage="conjunction-after", goal=g, by_planning=ok)
    finally:
        pool.close()
        planner.close()
        for c in checkers:
            c.close()
    by_conj = sum(conj_before.values())
    within = sum(
        1
        for v in conj_learned.values()
        if v["status"] == JobOutcome.LEARNED and v["time_s"] <= conjunction_budget_s
    )
    versions = 1 + int(lifelong["learned"]) + int(report_p.changed)
    return {
        "scene": scene,
        "curriculum": len(curriculum),
        "learned": lifelong["learned"],
        "siblings": len(siblings),
        "siblings_by_planning_before": sum(before.values()),
        "siblings_by_planning_after": sum(after.values()),
        "conjunctions": len(conjunctions),
        "conjunctions_by_planning": by_conj,
        "conjunctions_by_planning_after": sum(conj_after.values()),
        "conjunctions_learned_within_budget": within,
        "conjunction_budget_s": conjunction_budget_s,
        "practice_s": round(practice_total, 3),
        "practice_by_action": {p.action: round(p.time_s, 3) for p in report_p.actions},
        "practice": report_p.to_json(),
        "separate_s": round(sum(v["time_s"] for v in alone.values()), 3) if separate else None,
        "separate_learned": sum(v["status"] == JobOutcome.LEARNED for v in alone.values())
        if separate
        else None,
        "versions": versions,
        "clock": clock,
        "wall_s": round(time.perf_counter() - t_all, 3),
        "goals": {
            "siblings": [
                {
                    "goal": g,
                    "before": before[g],
                    "after": after[g],
                    **_why(missed, g),
                    **alone.get(g, {}),
                }
                for g in before
            ],
            "conjunctions": [
                {
                    "goal": g,
                    "before": conj_before[g],
                    "after": conj_after[g],
                    **_why(missed, g),
                    **conj_learned.get(g, {}),
                }
                for g in conj_before
            ],
        },
        "final_kb": practised,
        "records": [str(r) for r in practised.goals],
        "recorded_before": [str(GoalRecord(r.goal, r.variant)) for r in kb.goals],
    }


def _why(missed: dict[tuple[str, str], str], goal: str) -> dict[str, str]:
    """`why_before` / `why_after`: what planning missed `goal` on, where it did."""
    return {
        f"why_{stage}": missed[(stage, goal)]
        for stage in ("before", "after")
        if (stage, goal) in missed
    }
