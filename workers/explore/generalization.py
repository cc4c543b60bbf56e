"""Generalization: reaching a goal with what was learned, used with other objects.

The knowledge is relaxed (`relax_types`: the duck may play the cube's part of a learned
action). A plan with the relaxed knowledge names a candidate: its last step with a goal literal
among its effects. The candidate is explored as the only key action (`generalize`), its
learned positions tried first, moved with the objects that take their parts. If every sample
fails at one step, other plans of the relaxed knowledge are executed as they are, each failure
taking back the roles it relied on (`generalize-plan`); a different candidate left then is
explored as the first was (`generalize-other`); a learned step that keeps failing at its
learned position is tried first at a fresh one (`generalize-repair`); and finally key actions
are sampled before the candidate (`generalize-prepend`). A success generalizes the learned
actions of the sequence to the objects they were used with (`extension`); nothing new is
created.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, replace

from domains_store.model import ROOT_TYPE, Atom, KnowledgeBase, Literal
from scenarios.vocabulary import SceneVocabulary
from workers.execution import execute_step
from workers.explore.completion import Completion, Reached
from workers.explore.config import ExplorerConfig, LengthStrategy
from workers.explore.context import ExplorationContext
from workers.explore.extension import (
    Extension,
    generalize_action,
    make_positions_permanent,
    next_extension_number,
)
from workers.explore.phase import (
    ExplorationResult,
    GoalReached,
    KeyAction,
    Phase,
    PhaseEnd,
    PhaseHost,
)
from workers.explore.roles import (
    Role,
    roles_for_effect,
    roles_used,
    similar_size,
    without_roles,
)
from workers.explore.sampling import transfer_position
from workers.explore.step import Step
from workers.world import Box, GeometricWorld

log = logging.getLogger(__name__)


def relax_types(
    kb: KnowledgeBase,
    entities: Sequence[str],
    others: Sequence[str],
    vocabulary: SceneVocabulary,
    may_play: Callable[[str, str], bool] | None = None,
) -> KnowledgeBase:
    """The KB for generalization: goal entities may fill any learned parameter of their kind
    (they get every learned sub-type of the types they have, e.g. `item-cube1-1`), other relevant
    objects that have no learned role yet every learned parameter type below their first type,
    and learned actions keep their learned positions but may use them with any objects.
    With `may_play(obj, holder)`, an object gets a learned type only if it may play the part
    of an object that has it (see `roles.similar_size`)."""
    domain = kb.domain
    h = domain.hierarchy
    param_types = sorted(
        {p.type for m in domain.meta_actions for p in m.action.parameters} - {ROOT_TYPE}
    )
    # Learned roles only: the duck may play the cube's part, not become a drawer.
    learned = set(param_types)
    holders: dict[str, list[str]] = {}
    for o, have in kb.all_objects():
        for t in have:
            if t in learned:
                holders.setdefault(t, []).append(o)

    def plausible(obj: str, t: str) -> bool:
        if may_play is None:
            return True
        return any(may_play(obj, holder) for holder in holders.get(t, ()))

    for e in entities:
        types = kb.object_types.get(e)
        if not types:
            continue
        kb = kb.with_object_types(
            e,
            [
                t.name
                for t in domain.types
                if t.name in learned
                and not vocabulary.is_position_type(domain, t.name)
                and any(h.known(b) and h.is_subtype(t.name, b) for b in types)
                and plausible(e, t.name)
            ],
        )
    for o in others:
        types = kb.object_types.get(o)
        if not types or o in entities:
            continue
        if learned.intersection(types[1:]):
            # it has a role in what was learned already: it keeps that one (otherwise every
            # known object could play every part, and grounding a learned action with nine
            # parameters explodes)
            continue
        kb = kb.with_object_types(
            o,
            [
                t
                for t in param_types
                if t != types[0] and h.is_subtype(t, types[0]) and plausible(o, t)
            ],
        )
    # Learned positions stay tied to their actions, but no longer to the objects.
    metas = tuple(
        replace(
            m,
            parameterizations=tuple(
                sorted(
                    {
                        tuple((k, v) for k, v in p if v in kb.position_index)
                        for p in m.parameterizations
                    }
                    - {()}
                )
            ),
        )
        for m in domain.meta_actions
    )
    return replace(kb, domain=replace(kb.domain, meta_actions=metas))


def repair_key(
    kb: KnowledgeBase, step: Step | None, vocabulary: SceneVocabulary
) -> KeyAction | None:
    """`step` as a key action with its objects kept and its positions left to sample, if it
    is a learned action with position parameters; otherwise None."""
    if step is None:
        return None
    meta = kb.domain.meta_action(step.action)
    if meta is None:
        return None
    params = meta.action.parameters
    if not any(vocabulary.is_position_type(kb.domain, p.type) for p in params):
        return None
    given = tuple(
        (p.name, a)
        for p, a in zip(params, step.args, strict=True)
        if not vocabulary.is_position_type(kb.domain, p.type)
    )
    return KeyAction(step.action, given)


@dataclass(frozen=True)
class _Candidate:
    """A key action being generalized (private to `explore`): the relaxed knowledge it was
    planned with and its phases sample with, the relevant objects, the key action, and per
    position parameter the positions to try first (`reused_positions`)."""

    relaxed: KnowledgeBase
    relevant: tuple[str, ...]
    key: KeyAction
    reuse: Mapping[str, Sequence[str]]

    def phase(
        self,
        name: str,
        budget: float,
        given: tuple[KeyAction, ...] = (),
        lengths: tuple[int, int] = (1, 1),
        strategy: LengthStrategy = LengthStrategy.FULL,
        reuse: Mapping[str, Sequence[str]] | None = None,
        learned_keys: bool = False,
    ) -> Phase:
        """A generalization phase for this candidate: its key actions `given` (default: the
        candidate alone), its reused positions unless `reuse` is given."""
        return Phase(
            name,
            budget,
            self.relaxed,
            self.relevant,
            "generalize",
            given or (self.key,),
            lengths,
            strategy,
            self.reuse if reuse is None else reuse,
            obstacle_bias=0.5,
            learned_keys=learned_keys,
        )


def _candidate(
    host: PhaseHost, relaxed: KnowledgeBase, relevant: tuple[str, ...], key: KeyAction
) -> _Candidate:
    """`key` as the candidate to generalize with `relaxed`, announced (a
    `generalization_candidate` event), its learned positions moved with the objects that take
    their parts (new positions of `ctx.positions`)."""
    ctx = host.ctx
    ctx.progress.emit("generalization_candidate", action=key.action, given=dict(key.given))
    return _Candidate(relaxed, relevant, key, reused_positions(ctx, key))


def explore(host: PhaseHost, budget: float) -> ExplorationResult | None:
    """The generalization phases (see the module docstring) within `budget` seconds, in
    order until one finds what is kept. None at once if the knowledge has learned nothing, or
    (a `generalize` summary logged) if the relaxed knowledge plans no candidate."""
    ctx = host.ctx
    kb = ctx.kb
    if not kb.domain.meta_actions:
        return None
    t0 = time.perf_counter()
    # The closest objects are the likeliest to play the parts the learned action needs.
    relevant = host.relevant(kb, min(host.config.radii))
    relaxed = relax_types(
        kb, host.entities, relevant, host.config.vocabulary, may_play(ctx, host.config)
    )
    key = plan_candidate(ctx, relaxed, host.init)
    if key is None:
        host.log_phase(
            {
                "phase": "generalize",
                "candidate": None,
                "time_s": round(time.perf_counter() - t0, 3),
            }
        )
        return None
    candidate = _candidate(host, relaxed, relevant, key)
    t_phase = ctx.clock.elapsed()

    def left() -> float:
        """Seconds of `budget` left."""
        return budget - (ctx.clock.elapsed() - t_phase)

    end = host.run_phase(candidate.phase("generalize", budget))
    if end.result is not None or end.stuck_at is None:
        return end.result
    return _when_stuck(host, candidate, end, left)


def _when_stuck(
    host: PhaseHost, candidate: _Candidate, end: PhaseEnd, left: Callable[[], float]
) -> ExplorationResult | None:
    """After every completion of `candidate` failed at one step (`end.stuck_at`): the phases
    `generalize-plan`, `generalize-other`, `generalize-repair` and `generalize-prepend`, in
    order until one finds what is kept, within the `left()` seconds."""
    # The relaxed knowledge may have given an object a part it cannot play (container2 as
    # the table). Other plans of it are executed as they are, each failure taking back the
    # roles it relied on; if that leaves another candidate, it is explored as the first was.
    relaxed = candidate.relaxed
    narrowed, found = by_plans(host, relaxed, candidate.relevant, left() / 3)
    if found is not None:
        return found
    other = plan_candidate(host.ctx, narrowed, host.init) if narrowed is not relaxed else None
    if other is not None and other != candidate.key and left() > 0:
        candidate = _candidate(host, narrowed, candidate.relevant, other)
        end = host.run_phase(candidate.phase("generalize-other", left() / 2))
        if end.result is not None or end.stuck_at is None:
            return end.result
    repair = repair_key(candidate.relaxed, end.stuck_at, host.config.vocabulary)
    if repair is not None and left() > 0:
        # The step every completion fails at is a learned action at its learned position
        # (lid2 set down where lid1 was): the same step, at a position drawn anew, goes
        # first as a key action; closed-loop completion plans the rest from what it does.
        given = (repair, candidate.key)
        end = host.run_phase(candidate.phase("generalize-repair", left() / 2, given, (2, 2)))
        if end.result is not None:
            return end.result
    return _prepend(host, candidate, left())


def _prepend(host: PhaseHost, candidate: _Candidate, rest: float) -> ExplorationResult | None:
    """The `generalize-prepend` phase for `rest` seconds (None at once if none are left):
    every completion of the candidate alone fails at one step (e.g. grasping what the prior
    did not know to uncover first), so key actions are sampled before it, as C2's prepend
    phase does. The key actions drawn may be learned ones too (lid1 off container1, as the
    prior learned it, before the duck under it is grasped), at their learned positions half
    of the time."""
    if rest <= 0:
        return None
    kb = host.ctx.kb
    reuse_all = {k: list(v) for k, v in candidate.reuse.items()}
    for m in candidate.relaxed.domain.meta_actions:
        for record in m.parameterizations:
            for k, v in record:
                if v in kb.position_index and m.name != candidate.key.action:
                    reuse_all.setdefault(k, []).append(v)
    phase = candidate.phase(
        "generalize-prepend",
        rest,
        lengths=(2, max(2, host.config.l_max)),
        strategy=LengthStrategy.ALTERNATING,
        reuse=reuse_all,
        learned_keys=True,
    )
    return host.run_phase(phase).result


def has_achievers(kb: KnowledgeBase, goal: Sequence[Literal], init: frozenset[Atom]) -> bool:
    """False if some literal of `goal` that does not hold in `init` is an effect of no action
    of `kb` whose parameters may take its objects (constants match, a parameter's object has a
    type within the parameter's, one parameter one object): then no plan reaches `goal`, and
    the planner need not be asked. True otherwise (a plan may still not exist)."""
    h = kb.domain.hierarchy
    types = dict(kb.all_objects())
    effects = [
        (e, {p.name: p.type for p in a.parameters})
        for a in kb.domain.all_actions()
        for e in a.effects
    ]

    def fits(lit: Literal, effect: Literal, params: Mapping[str, str]) -> bool:
        if effect.positive != lit.positive or effect.atom.predicate != lit.atom.predicate:
            return False
        bound: dict[str, str] = {}
        for term, obj in zip(effect.atom.args, lit.atom.args, strict=True):
            if term not in params:
                if term != obj:
                    return False
            elif bound.setdefault(term, obj) != obj or not any(
                h.is_subtype(t, params[term]) for t in types.get(obj, ())
            ):
                return False
        return True

    for lit in goal:
        if lit.holds_in(init):
            continue
        if not any(fits(lit, e, params) for e, params in effects):
            return False
    return True


def plan_candidate(
    ctx: ExplorationContext, relaxed: KnowledgeBase, init: frozenset[Atom]
) -> KeyAction | None:
    """The key action to generalize: in a plan with `relaxed` from `init`, the last step with
    a goal literal among its effects, with the parameters of those effects bound as in the
    plan. None if `relaxed` has no plan or no such step (at once, without the planner, if no
    action of `relaxed` may achieve a goal literal: `has_achievers`)."""
    if not has_achievers(relaxed, ctx.goal, init):
        return None
    result = ctx.plan(relaxed, init, ctx.goal)
    if not result.solved or not result.plan:
        return None
    goal = set(ctx.goal)
    for step in reversed(result.plan):
        action = relaxed.domain.action(step[0])
        binding = action.binding(step[1:])
        ground = action.ground(tuple(step[1:]))
        lifted = [g for e, g in zip(ground.effects, action.effects, strict=True) if e in goal]
        if not lifted:
            continue
        fixed = sorted({a for g in lifted for a in g.atom.args if a.startswith("?")})
        return KeyAction(step[0], tuple((p, binding[p]) for p in fixed))
    return None


def reused_positions(ctx: ExplorationContext, candidate: KeyAction) -> dict[str, list[str]]:
    """Per position parameter of the candidate's learned action, the positions to try
    first: each learned one, moved with the object it belonged to when the candidate puts
    another object in that part (a moved one is a new position of `ctx.positions`)."""
    kb = ctx.kb
    reuse: dict[str, list[str]] = {}
    meta = kb.domain.meta_action(candidate.action)
    if meta is None:
        return reuse
    given = dict(candidate.given)
    for record in meta.parameterizations:
        objects = {k: v for k, v in record if v not in kb.position_index}
        for k, v in record:
            if v not in kb.position_index:
                continue
            moved = transfer_position(ctx.sampler, kb.position_index[v].xyz, objects, given)
            reuse.setdefault(k, []).append(moved.name if moved else v)
    return reuse


def by_plans(
    host: PhaseHost, relaxed: KnowledgeBase, relevant: tuple[str, ...], budget: float
) -> tuple[KnowledgeBase, ExplorationResult | None]:
    """Plans with the relaxed knowledge, executed as they are (at most
    `config.generalize_plans` of them, within `budget`): the `generalize-plan` phase. A plan
    whose execution reaches the goal and whose generalization verifies is the result. When one
    fails, roles its failing step gave objects are taken back: those the effect that did not
    happen rests on, or all of the step's if its skill failed (every role of the plan if it ran
    through without the goal or what it taught did not verify). The next plan is made without
    them: the duck is not set down where the cube was, but the lid may still come off it as
    off the cube.

    Returns the relaxed knowledge without the roles taken back, and the result (None if no
    plan was learned). After: the phase's summary is logged, each plan executed counted as an
    iteration; the world is in some state (callers restore)."""
    ctx = host.ctx
    record = Phase("generalize-plan", budget, relaxed, relevant, "generalize")
    name = record.name
    t0 = ctx.clock.elapsed()
    taken: list[Role] = []
    tried = 0
    result: ExplorationResult | None = None
    ctx.progress.phase = name
    ctx.progress.emit(
        "phase_started", phase=name, budget_s=round(budget, 2), relevant=list(relevant)
    )
    while tried < host.config.generalize_plans and ctx.clock.elapsed() - t0 < budget:
        ctx.progress.check_stop()
        ctx.progress.tick(n=tried, length=0)
        planned = _next_plan(host, relaxed, taken)
        if planned is None:
            break
        work, steps, roles = planned
        tried += 1
        host.count_iteration()
        result, back, why = _execute_plan(host, record, work, steps, roles, tried)
        if result is not None:
            break
        ctx.progress.emit(
            "generalization_failed",
            phase=name,
            roles=[str(r) for r in back],
            reason=why,
        )
        log.info("phase %s: plan %d failed (%s); taking back %s", name, tried, why, back)
        taken.extend(r for r in back if r not in taken)
    host.log_phase(
        {
            "phase": name,
            "time_s": round(ctx.clock.elapsed() - t0, 3),
            "iterations": tried,
            "success": result is not None,
            "roles_taken_back": [str(r) for r in taken],
        }
    )
    ctx.progress.emit("phase_finished", phase=name, success=result is not None, iterations=tried)
    return without_roles(ctx.kb, relaxed, taken), result


def _next_plan(
    host: PhaseHost, relaxed: KnowledgeBase, taken: Sequence[Role]
) -> tuple[KnowledgeBase, list[Step], list[Role]] | None:
    """The next plan to try in `by_plans`: the knowledge it was made with (`relaxed` without
    the roles `taken` back), its steps and the learned roles they give objects. None if no
    plan is left, or it gives no object a learned role (nothing to generalize: the sampling
    phases explore)."""
    ctx = host.ctx
    work = without_roles(ctx.kb, relaxed, taken)
    planned = ctx.plan(work, host.init, ctx.goal)
    if not planned.solved or not planned.plan:
        return None
    steps = [Step(s[0], tuple(s[1:])) for s in planned.plan]
    roles = roles_used(ctx.kb, work, steps, host.config.vocabulary)
    if not roles:
        return None
    return work, steps, roles


def _execute_plan(
    host: PhaseHost,
    record: Phase,
    work: KnowledgeBase,
    steps: list[Step],
    roles: list[Role],
    n: int,
) -> tuple[ExplorationResult | None, list[Role], str]:
    """Execute plan number `n` of `by_plans` (`steps`, made with `work`, giving `roles`) as
    it is, announced as a `generalization_candidate`. If it reaches the goal, the success is
    handed to the host (`succeed`, for the phase `record`): (the result, [], "") if it is
    kept. Otherwise (None, the roles to take back, why)."""
    ctx = host.ctx
    vocabulary = host.config.vocabulary
    ctx.progress.emit(
        "generalization_candidate",
        action=roles[-1].action,
        given={str(r.param): r.obj for r in roles if r.action == roles[-1].action},
    )
    positions = [
        a
        for s in steps
        for p, a in zip(work.domain.action(s.action).parameters, s.args, strict=True)
        if vocabulary.is_position_type(work.domain, p.type)
    ]
    work = ctx.positions.add_to(work, positions)
    run = ctx.run_sequence(work, steps)
    if run.reached and run.goal_at is not None and run.goal_at >= 0:
        main = tuple(steps[: run.goal_at + 1])
        ctx.progress.emit("goal_reached", phase=record.name, n=n, sequence=[str(s) for s in main])
        completion = Completion((), main, (len(main) - 1,))
        # what refinement's trials reach is of no use to a later phase: dropped
        reached: list[Reached] = []
        result = host.succeed(GoalReached(record, work, completion, run), reached)
        if result is not None:
            return result, [], ""
        return None, roles, "what it taught did not verify"
    at = run.failed_at if run.failed_at is not None else len(steps) - 1
    mine = roles_used(ctx.kb, work, steps[at : at + 1], vocabulary)
    missing = missing_effect(ctx, work, steps, at) if mine else None
    # Of the step's roles, the ones the effect that did not happen rests on (container2 as
    # the table the lid was to land on, not the duck as the cube it uncovers); all of them if
    # the skill itself failed.
    named = roles_for_effect(work, steps[at], mine, missing) if missing else []
    why = f"step {at} {steps[at]} " + (
        f"failed: {run.reason}" if run.failed_at is not None else "left the goal false"
    )
    return None, named or mine or roles, why


def missing_effect(
    ctx: ExplorationContext, kb: KnowledgeBase, steps: Sequence[Step], at: int
) -> Literal | None:
    """The effect whose absence made `steps[at]` fail: the step is executed again after the
    steps before it (restored from the execution cache). None if it failed otherwise (a skill
    that could not run) or does not fail again.

    After: the world is where that step left it."""
    before = ctx.run_sequence(kb, steps[:at], stop_at_goal=False)
    if before.failed_at is not None:
        return None
    step = steps[at]
    rep = execute_step(ctx.world, kb, step.pddl, dict(step.continuous), index=at)
    return None if rep.success else rep.failed_effect


def may_play(ctx: ExplorationContext, config: ExplorerConfig) -> Callable[[str, str], bool] | None:
    """Whether an object may play a part another played, by their sizes in the initial state
    (`roles.similar_size` within `config.role_size_ratio`); None (any may) in a world without
    geometry or with the ratio 0.

    After: the world is in its initial state."""
    ratio = config.role_size_ratio
    world = ctx.world
    if ratio <= 0 or not isinstance(world, GeometricWorld):
        return None
    world.restore(ctx.initial_state)
    boxes: dict[str, Box | None] = {}

    def box(name: str) -> Box | None:
        if name not in boxes:
            try:
                boxes[name] = world.bounding_box(name)
            except KeyError:
                boxes[name] = None
        return boxes[name]

    def check(obj: str, holder: str) -> bool:
        a, b = box(obj), box(holder)
        return a is None or b is None or similar_size(a, b, ratio)

    return check


def extension(ctx: ExplorationContext, completion: Completion) -> Extension:
    """What a generalization phase's success keeps: `ctx.kb` with the sequence's positions
    made permanent and each learned action it used generalized to the objects it was used with
    (the changed actions; none is new)."""
    kb = ctx.kb
    number = next_extension_number(kb)
    kb, steps = make_positions_permanent(ctx.positions, kb, completion.steps, number)
    kb, changed = generalize_sequence(kb, steps, ctx.config.vocabulary)
    return Extension(kb, (), tuple(changed))


def generalize_sequence(
    kb: KnowledgeBase, steps: Sequence[Step], vocabulary: SceneVocabulary
) -> tuple[KnowledgeBase, list[str]]:
    """Generalize every meta-action used in `steps` to the objects it was used with."""
    changed: list[str] = []
    for s in steps:
        if kb.domain.meta_action(s.action) is not None:
            kb = generalize_action(kb, s, vocabulary)
            if s.action not in changed:
                changed.append(s.action)
    return kb, changed
