"""Practice: a learned action tried on its siblings, so that what was learned for one object
carries over to the others by planning alone.

A meta-action is learned with the objects of one goal (the cube into container1). Its
*siblings* are the goals its effects name with other objects of compatible kinds: the same
kind in the scene's words (a loose item for a loose item, a drawer for a drawer) and of a like
size (`roles.similar_size`: the duck may stand in for the cube, the table not for container1).
Practice explores each sibling with the knowledge so far, in a short budget; exploration with
prior knowledge tries generalization first (the action's types relaxed for the new objects), so
a sibling the action already fits is learned as the action *widened* (the object gets the
action's parameter type, a verified binding of its position is recorded) rather than copied.
What verifies is kept, with every goal recorded before re-checked as always; a sibling that
fails is reported, so it is not tried again for the same action.
"""

from __future__ import annotations

import itertools
import logging
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

from domains_store.model import Atom, GoalRecord, KnowledgeBase, Literal
from domains_store.outcomes import JobOutcome
from scenarios.vocabulary import SceneVocabulary
from workers.explore.api import GoalRequest, run_goal
from workers.explore.context import clock_named
from workers.explore.observation import observe_state
from workers.explore.roles import similar_size
from workers.explore.verification import Verifier, WorldPool
from workers.planning.base import Planner
from workers.world import GeometricWorld, World

log = logging.getLogger(__name__)

#: the size ratio within which an object may stand in for another as a sibling: tighter than
#: generalization's 3 (which lets an object *play a part* of a plan), since a sibling goal is
#: to be reached as the original was (the tall box, 2.2 times the cube's height, is not its
#: sibling; the can, 1.7 times, is)
SIZE_RATIO = 2.0
#: siblings practised per action at most
MAX_SIBLINGS = 12


def _kinds(kb: KnowledgeBase, obj: str, scene_types: frozenset[str]) -> frozenset[str]:
    """What `obj` is in the scene's own words (its types the scene's initial domain declares)."""
    return frozenset(t for t in kb.object_types.get(obj, ()) if t in scene_types)


def _box(world: World, obj: str) -> Any:
    if not isinstance(world, GeometricWorld):
        return None
    try:
        return world.bounding_box(obj)
    except KeyError:
        return None


def _siblings_of(
    kb: KnowledgeBase,
    world: World,
    learned: Sequence[str],
    scene_types: frozenset[str],
    ratio: float,
    models: dict[str, str],
) -> tuple[str, ...]:
    """The objects that may stand in for those `learned` with: one of their kinds in the
    scene's words; furniture (what cannot be grasped) made alike (`models`: the other
    container, not the shelf); anything else (in a world with geometry) of a like size to one
    of them."""
    kinds = {_kinds(kb, o, scene_types) for o in learned}
    made = {models[o] for o in learned if o in models}
    boxes = [b for b in (_box(world, o) for o in learned) if b is not None]
    h = kb.domain.hierarchy
    out = []
    for obj, types in kb.objects:
        if obj in kb.position_index or _kinds(kb, obj, scene_types) not in kinds:
            continue
        graspable = any(h.known(t) and h.is_subtype(t, "item-graspable") for t in types)
        if not graspable and made and obj in models:
            if models[obj] not in made:
                continue
        else:
            box = _box(world, obj)
            if boxes and box is not None and not any(similar_size(box, b, ratio) for b in boxes):
                continue
        out.append(obj)
    return tuple(sorted(out))


def _fits(world: World, container: str, obj: str) -> bool:
    """True if `obj`'s box, standing as it does, fits `container`'s: no taller, and its two
    level extents within the container's (turned as needed). True without geometry."""
    a, b = _box(world, container), _box(world, obj)
    if a is None or b is None:
        return True
    ca = sorted((a[1][k] - a[0][k] for k in range(2)), reverse=True)
    cb = sorted((b[1][k] - b[0][k] for k in range(2)), reverse=True)
    height = (b[1][2] - b[0][2]) <= (a[1][2] - a[0][2])
    return height and all(x <= y for x, y in zip(cb, ca, strict=True))


def sibling_goals(
    kb: KnowledgeBase,
    world: World,
    name: str,
    vocabulary: SceneVocabulary,
    scene_types: frozenset[str],
    init: frozenset[Atom] = frozenset(),
    ratio: float = SIZE_RATIO,
) -> list[tuple[Literal, ...]]:
    """The one-literal goals meta-action `name`'s positive effects (of the discovery predicates)
    name with siblings of the objects it was learned with (`_siblings_of`); none that `kb`
    records, that holds in `init`, that names one object twice, or that puts an object into a
    container it does not fit (the vocabulary's containment predicate). Sorted."""
    meta = kb.domain.meta_action(name)
    if meta is None:
        return []
    from scenarios.knowledge import entity_models

    models = entity_models(kb.scene) if kb.scene else {}
    wanted = set(vocabulary.discovery_predicates) or {
        p.name for p in kb.domain.predicates if p.name not in vocabulary.volatile_predicates
    }
    types = {p.name: p.type for p in meta.action.parameters}
    recorded = {g.goal for g in kb.goals}
    out: set[tuple[Literal, ...]] = set()
    for eff in meta.action.effects:
        if not eff.positive or eff.atom.predicate not in wanted:
            continue
        pools: list[tuple[str, ...]] = []
        for term in eff.atom.args:
            if term not in types:
                pools.append((term,))
            elif vocabulary.is_position_type(kb.domain, types[term]):
                pools = []
                break
            else:
                learned = kb.objects_of_type(types[term])
                pools.append(_siblings_of(kb, world, learned, scene_types, ratio, models))
        for combo in itertools.product(*pools) if pools else ():
            if len(set(combo)) < len(combo):
                continue
            if (
                eff.atom.predicate == vocabulary.containment_predicate
                and len(combo) == 2
                and not _fits(world, combo[0], combo[1])
            ):
                continue
            goal = (Literal(Atom(eff.atom.predicate, combo), True),)
            if goal in recorded or goal[0].atom in init:
                continue
            out.add(goal)
    return sorted(out)


@dataclass
class Practised:
    """What practising one action did: the goals reached (learned or already reached by
    planning), those that failed, those ruled out before (`skipped`) and those there was no
    time for (`untried`), and the time it took."""

    action: str
    ok: list[str] = field(default_factory=list)
    failed: list[str] = field(default_factory=list)
    skipped: list[str] = field(default_factory=list)
    #: siblings the budget left no time for
    untried: list[str] = field(default_factory=list)
    time_s: float = 0.0
    #: the objects each goal names that the action was not learned with (for the message)
    labels: dict[str, str] = field(default_factory=dict)

    def summary(self) -> str:
        """`practised place-inside-1: lego, can ok; tall_box failed`."""
        ok = ", ".join(self.labels.get(g, g) for g in self.ok)
        bad = ", ".join(self.labels.get(g, g) for g in self.failed)
        parts = [f"{ok} ok"] if ok else []
        if bad:
            parts.append(f"{bad} failed")
        return f"practised {self.action}: {'; '.join(parts) or 'nothing to try'}"

    def to_json(self) -> dict[str, Any]:
        return {
            "action": self.action,
            "ok": self.ok,
            "failed": self.failed,
            "skipped": self.skipped,
            "untried": self.untried,
            "time_s": round(self.time_s, 3),
            "message": self.summary(),
        }


@dataclass
class PracticeReport:
    """The knowledge after practice and what each action's practice did."""

    kb: KnowledgeBase
    actions: list[Practised] = field(default_factory=list)

    @property
    def changed(self) -> bool:
        return any(p.ok for p in self.actions)

    @property
    def message(self) -> str:
        return "; ".join(p.summary() for p in self.actions) or "nothing to practise"

    def to_json(self) -> dict[str, Any]:
        return {
            "actions": [p.to_json() for p in self.actions],
            "message": self.message,
            "changed": self.changed,
        }


def _label(goal: tuple[Literal, ...], learned: set[str]) -> str:
    names = [a for lit in goal for a in lit.atom.args if a not in learned]
    return " ".join(names) or " ".join(str(g) for g in goal)


@dataclass(frozen=True)
class PracticeWorld:
    """A scene's world made ready for practising `kb`'s actions (`practice_world`): its
    initial state saved, a verifier over the pool it is the base world of, the robot's view
    of every object there, and the scene's vocabulary and types."""

    world: World
    initial: int
    scene_kb: KnowledgeBase
    verifier: Verifier
    init: frozenset[Atom]
    vocabulary: SceneVocabulary
    scene_types: frozenset[str]


def practice_world(
    kb: KnowledgeBase,
    scene: str,
    world: World,
    scene_kb: KnowledgeBase,
    pool: WorldPool,
    planner: Planner,
    checkers: Sequence[Planner],
) -> PracticeWorld:
    """`world` of `scene` (with its objects `scene_kb`) ready for practice with `kb`.

    After: the world's present state is saved as its initial state and registered in `pool`
    as the base world; the verifier checks with `planner` and `checkers` over `pool`, leaving
    out `kb`'s volatile predicates, as the robot's view of the objects does."""
    from scenarios.knowledge import scene_kb as initial_kb
    from workers.explore.scene_info import scene_vocabulary, volatile_predicates

    initial = world.save()
    pool.register("", world, initial, scene_kb)
    volatile = volatile_predicates(kb)
    verifier = Verifier(pool, planner, volatile, checkers=checkers)
    work = kb.on_scene_objects(scene_kb)
    init = observe_state(world, work, sorted(o for o, _ in work.all_objects()), volatile)
    scene_types = frozenset(t.name for t in initial_kb(scene).domain.types)
    return PracticeWorld(
        world, initial, scene_kb, verifier, init, scene_vocabulary(kb), scene_types
    )


@dataclass(frozen=True)
class _Practice:
    """How every sibling goal of a practice is explored: in `world` from saved state
    `initial`, with one planner and verifier, `method`, the seed the goals' seeds start from,
    `budget_s` per action on `clock` (read by `now`), and the callers' hooks."""

    world: World
    initial: int
    planner: Planner
    verifier: Verifier
    method: str
    seed: int
    clock: str
    now: Callable[[], float]
    budget_s: float
    scene_kb: KnowledgeBase | None
    protect: Sequence[GoalRecord]
    on_goal: Callable[[str, str, str], None] | None
    should_stop: Callable[[], bool] | None


def practise(
    kb: KnowledgeBase,
    world: World,
    initial: int,
    names: Sequence[str],
    *,
    vocabulary: SceneVocabulary,
    scene_types: frozenset[str],
    budget_s: float,
    planner: Planner,
    verifier: Verifier,
    method: str = "OFL",
    seed: int = 0,
    clock: str = "wall",
    skip: Callable[[str, str], bool] | None = None,
    scene_kb: KnowledgeBase | None = None,
    init: frozenset[Atom] = frozenset(),
    max_goals: int = MAX_SIBLINGS,
    protect: Sequence[GoalRecord] = (),
    on_goal: Callable[[str, str, str], None] | None = None,
    should_stop: Callable[[], bool] | None = None,
) -> PracticeReport:
    """Practise each meta-action of `names`: explore its sibling goals (`sibling_goals`, at most
    `max_goals`, none that `skip(action, goal)` rules out) one after the other with the
    knowledge so far, `budget_s` seconds (of `clock`) for the action's siblings together, each
    goal the time left over the goals left; those not reached are tried once more, in the time
    left, with what the others taught. Every sibling learned or reached by planning is
    kept in the knowledge (verified as any extension, with no recorded goal forgotten).
    `protect` are goals to keep reaching besides those `kb` records. `on_goal(action, goal,
    outcome)` sees each. The world ends in `initial`."""
    how = _Practice(
        world, initial, planner, verifier, method, seed, clock, clock_named(clock), budget_s,
        scene_kb, protect, on_goal, should_stop,
    )  # fmt: skip
    report = PracticeReport(kb)
    for name in names:
        meta = report.kb.domain.meta_action(name)
        if meta is None:
            continue
        done = Practised(name)
        report.actions.append(done)
        learned = {
            o
            for p in meta.action.parameters
            for o in report.kb.objects_of_type(p.type)
            if not vocabulary.is_position_type(report.kb.domain, p.type)
        }
        goals = sibling_goals(report.kb, world, name, vocabulary, scene_types, init)
        todo = []
        for goal in goals:
            text = " ".join(str(g) for g in goal)
            done.labels[text] = _label(goal, learned)
            if skip is not None and skip(name, text):
                done.skipped.append(text)
            else:
                todo.append(goal)
        _practise_one(how, report, done, todo[:max_goals])
    world.restore(initial)
    return report


def _practise_one(
    how: _Practice, report: PracticeReport, done: Practised, todo: list[tuple[Literal, ...]]
) -> None:
    """Explore the goals `todo` of action `done.action` in two rounds within the budget.

    After: `report.kb` keeps every goal reached; `done` lists each goal reached, failed
    (tried, not reached) or untried (no time left), and the time it took."""
    name = done.action
    t0 = how.now()
    # Two passes: what failed first is tried again with what the others taught (a
    # position learned for the duck in container2 serves the can), in the time left.
    last: dict[str, str] = {}
    for round_ in range(2):
        again: list[tuple[Literal, ...]] = []
        for k, goal in enumerate(todo):
            text = " ".join(str(g) for g in goal)
            left = how.budget_s - (how.now() - t0)
            if left <= 0 or (how.should_stop is not None and how.should_stop()):
                again.append(goal)
                continue
            request = GoalRequest(
                goal,
                method=how.method,
                budget_s=left / (len(todo) - k),
                seed=how.seed + k + round_ * len(todo),
                clock=how.clock,
            )
            outcome = run_goal(
                report.kb,
                how.world,
                request,
                planner=how.planner,
                verifier=how.verifier,
                initial_state=how.initial,
                scene_kb=how.scene_kb,
                should_stop=how.should_stop,
                protect=how.protect,
            )
            log.info("practice %s: %s %s", name, text, outcome.status)
            last[text] = outcome.status
            if outcome.status in (JobOutcome.LEARNED, JobOutcome.SOLVED_BY_PLANNING):
                report.kb = outcome.kb
                done.ok.append(text)
                if how.on_goal is not None:
                    how.on_goal(name, text, outcome.status)
            else:
                again.append(goal)
        todo = again
        if not todo:
            break
    for goal in todo:
        text = " ".join(str(g) for g in goal)
        (done.failed if text in last else done.untried).append(text)
        if how.on_goal is not None and text in last:
            how.on_goal(name, text, last[text])
    done.time_s = how.now() - t0
