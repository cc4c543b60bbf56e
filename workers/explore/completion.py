"""Sequence completion (Algorithm 2): the planner fills in what each key action needs."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace

from domains_store.model import Atom, KnowledgeBase, Literal
from scenarios.vocabulary import SceneVocabulary
from workers.explore.context import ExplorationContext, SequenceRun
from workers.explore.observation import observe_positions, observe_state
from workers.explore.sampling import (
    Sampler,
    continuous_specs,
    redraw_position,
    sample_continuous,
    sample_position,
)
from workers.explore.step import Step
from workers.planning.grounding import fluent_predicates

#: key actions executed so far, and the state observed after them: a key boundary that
#: closed-loop completion reached
Reached = tuple[tuple[Step, ...], frozenset[Atom]]


@dataclass(frozen=True)
class Scope:
    """What completion works from in one phase: the start state as the robot observed it, the
    relevant objects (plans are first made over them, fresh positions drawn in their boxes)
    and the objects closed-loop completion observes after each key action."""

    init: frozenset[Atom]
    relevant: tuple[str, ...]
    observed: tuple[str, ...] = ()


@dataclass(frozen=True)
class Completion:
    """A completed sequence.

    `pre` is the fill before the first key action: it becomes the preconditions of what is
    learned rather than part of it. `main` starts with the first key action; `keys` are the
    indices of the key actions in `main`.
    """

    pre: tuple[Step, ...]
    main: tuple[Step, ...]
    keys: tuple[int, ...]

    @property
    def steps(self) -> tuple[Step, ...]:
        return self.pre + self.main

    @property
    def key_steps(self) -> tuple[Step, ...]:
        return tuple(self.main[i] for i in self.keys)

    def then(self, fill: Sequence[Step], key: Step) -> Completion:
        """This completion followed by `fill` and the key action `key` (Algorithm 2's splice):
        the fill of the first key action is `pre`, a later one goes into `main` before its
        key action."""
        if not self.keys:
            return Completion(tuple(fill), (key,), (0,))
        return Completion(
            self.pre, (*self.main, *fill, key), (*self.keys, len(self.main) + len(fill))
        )

    def positions(self, kb: KnowledgeBase, vocabulary: SceneVocabulary) -> tuple[str, ...]:
        """Position arguments used anywhere in the sequence."""
        out = []
        for s in self.steps:
            action = kb.domain.action(s.action)
            for p, a in zip(action.parameters, s.args, strict=True):
                if vocabulary.is_position_type(kb.domain, p.type):
                    out.append(a)
        return tuple(sorted(set(out)))


def apply_step(kb: KnowledgeBase, state: frozenset[Atom], step: Step) -> frozenset[Atom]:
    """The robot's prediction of the state after `step` (its own model, deletes then adds)."""
    return kb.domain.action(step.action).ground(step.args).apply(state)


def ground_preconditions(kb: KnowledgeBase, step: Step) -> tuple[Literal, ...]:
    return kb.domain.action(step.action).ground(step.args).preconditions


def _resample_free_positions(
    sampler: Sampler,
    kb: KnowledgeBase,
    fill: list[Step],
    state: frozenset[Atom],
    goal: Sequence[Literal],
    relevant: Sequence[str],
    inflation: float,
) -> list[Step]:
    """Give fill steps fresh positions where the planner picked an arbitrary existing one.

    A position is fixed if the goal mentions it or a precondition that held before its step
    does (e.g. where the robot is); any other position is the planner's arbitrary choice and
    is replaced by a fresh sample, consistently across the fill."""
    fixed = {a for g in goal for a in g.atom.args}
    # A learned action restricted to recorded positions did not pick them arbitrarily.
    for step in fill:
        meta = kb.domain.meta_action(step.action)
        if meta is not None and meta.parameterizations:
            keys = {k for p in meta.parameterizations for k, _ in p}
            for p, a in zip(meta.action.parameters, step.args, strict=True):
                if p.name in keys:
                    fixed.add(a)
    renamed: dict[str, str] = {}
    out: list[Step] = []
    current = state
    for step in fill:
        action = kb.domain.action(step.action)
        ground = action.ground(step.args)
        held = {a for lit in ground.preconditions if lit.holds_in(current) for a in lit.atom.args}
        args = list(step.args)
        for i, (p, a) in enumerate(zip(action.parameters, step.args, strict=True)):
            position = sampler.vocabulary.is_position_type(kb.domain, p.type)
            if not position or a in fixed or a in held:
                continue
            if a not in renamed:
                pos = sample_position(sampler, relevant, inflation)
                if pos is None:
                    break
                renamed[a] = pos.name
            args[i] = renamed[a]
        new = Step(step.action, tuple(args), step.continuous)
        out.append(new)
        current = apply_step(kb, current, step)
    return out


def focus_objects(
    kb: KnowledgeBase,
    state: frozenset[Atom],
    key: Step,
    goal: Sequence[Literal],
    relevant: Sequence[str],
) -> frozenset[str]:
    """The objects a fill for `key` is first planned with: the relevant ones, those of the key
    action and of its preconditions, and those in a fluent atom of `state` with one of the
    latter (where the robot stands, what the object stands on)."""
    core = set(key.args) | {a for g in goal for a in g.atom.args}
    fluent = fluent_predicates(kb.domain)
    near = {
        a
        for atom in state
        if atom.predicate in fluent and not core.isdisjoint(atom.args)
        for a in atom.args
    }
    return frozenset(core | near | set(relevant))


def _fill(
    ctx: ExplorationContext,
    kb: KnowledgeBase,
    key: Step,
    state: frozenset[Atom],
    relevant: Sequence[str],
) -> tuple[list[Step], KnowledgeBase] | None:
    """The steps that make `key`'s preconditions true from `state` (planned), or None; with
    the knowledge plus the positions drawn for them (in boxes inflated by
    `config.bbox_inflation`)."""
    goal = []
    for lit in ground_preconditions(kb, key):
        if lit.atom.predicate == "=":
            if not lit.holds_in(state):
                return None
        else:
            goal.append(lit)
    if all(lit.holds_in(state) for lit in goal):
        return [], kb
    result = ctx.plan(kb, state, tuple(goal), focus_objects(kb, state, key, goal, relevant))
    if not result.solved:
        return None
    fill = [Step(s[0], tuple(s[1:])) for s in result.plan]
    inflation = ctx.config.bbox_inflation
    fill = _resample_free_positions(ctx.sampler, kb, fill, state, goal, relevant, inflation)
    kb = ctx.positions.add_to(kb, _positions_in(fill))
    fill = [
        Step(s.action, s.args, sample_continuous(ctx.rng, continuous_specs(ctx.world, s.action)))
        for s in fill
    ]
    return fill, kb


def _with_new_positions(
    ctx: ExplorationContext, kb: KnowledgeBase, scope: Scope
) -> frozenset[Atom]:
    """`scope.init` plus what holds of the sampled positions in `kb` in the initial state."""
    fresh = [p for p in kb.position_index if p in ctx.positions]
    if not fresh:
        return scope.init
    ctx.world.restore(ctx.initial_state)
    return scope.init | observe_positions(ctx.world, kb, scope.observed, fresh)


def _observe(
    ctx: ExplorationContext, kb: KnowledgeBase, init: frozenset[Atom], observed: Sequence[str]
) -> frozenset[Atom]:
    """The state now: atoms over the `observed` objects as measured, others as they were in
    `init` (measuring is what costs; far-away objects rarely change)."""
    # Volatile atoms hold now, but the plan's first move would leave them stale in the model.
    seen = observe_state(ctx.world, kb, observed, ctx.config.vocabulary.volatile_predicates)
    covered = set(observed) | {c for c, _ in kb.domain.constants} | set(kb.position_index)
    return seen | {a for a in init if not covered.issuperset(a.args)}


def complete_and_run(
    ctx: ExplorationContext,
    kb: KnowledgeBase,
    keys: Sequence[Step],
    scope: Scope,
    redraw: bool = False,
    reached: list[Reached] | None = None,
) -> tuple[Completion, SequenceRun] | None:
    """Complete and execute `keys`: in closed loop (`config.closed_loop`, the default) each key
    action's fill is planned from the state observed after executing everything before it, so
    side effects the model does not know about can still be planned with; in open loop, as
    Algorithm 2, from the model's prediction, and the whole sequence is executed afterwards.
    With `redraw` (closed loop), the sampled positions of a key action after the first are
    drawn again relative to their entity's box as it is when the key action is reached (a
    position in a drawer's box means the open drawer once it was opened).

    None if some fill cannot be planned; otherwise the completion (cut where execution
    stopped) and the run, which tells whether and where the goal was reached. After (closed
    loop): every key boundary reached, and where a whole sequence that neither failed nor
    reached the goal got to, is appended to `reached` (if given), in the order reached."""
    init = _with_new_positions(ctx, kb, scope)
    if not ctx.config.closed_loop:
        comp = complete_sequence(ctx, kb, keys, replace(scope, init=init))
        if comp is None:
            return None
        used = comp.positions(kb, ctx.config.vocabulary)
        return comp, ctx.run_sequence(ctx.positions.add_to(kb, used), comp.steps)
    comp = Completion((), (), ())
    state = init
    for n, key in enumerate(keys):
        if n:
            run = ctx.run_sequence(kb, comp.steps)
            if run.failed_at is not None or run.reached:
                return comp, run
            if redraw:
                key, kb = _redraw(ctx, kb, key)
            state = _observe(ctx, kb, init, scope.observed)
            if reached is not None:
                reached.append((comp.key_steps, state))
        got = _fill(ctx, kb, key, state, scope.relevant)
        if got is None:
            return None
        fill, kb = got
        comp = comp.then(fill, key)
    run = ctx.run_sequence(kb, comp.steps)
    if run.failed_at is None and not run.reached and reached is not None:
        # where the whole sequence got to, for a later sample to continue from
        reached.append((comp.key_steps, _observe(ctx, kb, init, scope.observed)))
    return comp, run


def _redraw(ctx: ExplorationContext, kb: KnowledgeBase, key: Step) -> tuple[Step, KnowledgeBase]:
    """`key` with its sampled positions drawn again in their entities' boxes as they are now."""
    args = list(key.args)
    for i, a in enumerate(args):
        new = redraw_position(ctx.sampler, a)
        if new is not None:
            args[i] = new.name
    if args == list(key.args):
        return key, kb
    return Step(key.action, tuple(args), key.continuous), ctx.positions.add_to(kb, args)


def complete_sequence(
    ctx: ExplorationContext, kb: KnowledgeBase, keys: Sequence[Step], scope: Scope
) -> Completion | None:
    """Algorithm 2: for each key action, plan from the tracked state to its preconditions and
    splice the fill in front of it; then apply the fill's and the key action's effects.

    Returns None if some key action's preconditions cannot be planned for (or an equality
    precondition is false). `kb` must already contain the positions the keys use."""
    state = _with_new_positions(ctx, kb, scope)
    comp = Completion((), (), ())
    for key in keys:
        got = _fill(ctx, kb, key, state, scope.relevant)
        if got is None:
            return None
        fill, kb = got
        for s in fill:
            state = apply_step(kb, state, s)
        state = apply_step(kb, state, key)
        comp = comp.then(fill, key)
    return comp


def _positions_in(steps: Sequence[Step]) -> list[str]:
    return [a for s in steps for a in s.args if a.startswith("sample-")]
