"""Lifting a successful sub-sequence into a meta-action the planner can use.

A sequence found by closed-loop exploration is planned piece by piece from *observed* states,
so it may rely on facts the robot's model never produced (the robot is observed `at` every
object within a metre, and a fill may set off from any of them). Lifted as it is, such a
sequence gives a meta-action whose preconditions no planned state satisfies (two robot places
at once). Here the sequence is first made consistent with the model, then regressed:

- `consistent_steps`: each step's *source* parameters (those in none of its action's positive
  effects, like a navigation's `?current_pos`) are rebound so that its preconditions hold in the
  model state tracked from the start, preferring what the latest step established;
- `regress`: the preconditions are those some step needs and no earlier step set (an atom an
  earlier step adds or deletes is never a precondition); a step needing what an earlier one
  made false is a contradiction;
- `net_effects`: the atoms whose value the sequence changes, without the ones it set and unset
  again (intermediate navigation places); with `universal_effects`, what the steps' universal
  deletes forget (a sequence that navigates ends being in reach of anything but where it
  went last);
- `check_action`: a new action is stored only if its preconditions do not contradict each
  other or the static facts, and it is applicable in the state it was learned in.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass

from domains_store.model import Action, Atom, KnowledgeBase, Literal, UniversalDelete
from workers.explore.sampling import static_predicates
from workers.explore.step import Step


@dataclass(frozen=True)
class Touch:
    """How a sequence changed one atom: its first and its last value, and whether the last
    setting is one execution does not verify."""

    first: bool
    last: bool
    unchecked: bool = False


def source_parameters(action: Action) -> frozenset[str]:
    """Parameters of `action` that occur in none of its positive effects: where the action
    starts from rather than what it produces (a navigation's `?current_pos`)."""
    produced = {a for lit in action.effects if lit.positive for a in lit.atom.args}
    return frozenset(p.name for p in action.parameters if p.name not in produced)


def _apply(
    state: dict[Atom, int],
    effects: Iterable[Literal],
    index: int,
    universal: Sequence[UniversalDelete] = (),
) -> None:
    """Deletes (universal ones included) then adds, recording for every true atom the index of
    the step that set it."""
    effects = list(effects)
    for atom in [a for a in state if any(u.matches(a) for u in universal)]:
        del state[atom]
    for lit in effects:
        if not lit.positive:
            state.pop(lit.atom, None)
    for lit in effects:
        if lit.positive:
            state[lit.atom] = index


def _rebind(
    kb: KnowledgeBase, step: Step, state: Mapping[Atom, int], fixed: frozenset[str]
) -> Step:
    """`step` with source parameters rebound so that its unmet preconditions hold in `state`
    (the newest supporting atoms first); unchanged if nothing needs or allows it."""
    action = kb.domain.action(step.action)
    binding = action.binding(step.args)
    ground = action.ground(step.args)
    if all(_holds(lit, state) for lit in ground.preconditions):
        return step
    free = [
        p.name
        for p in action.parameters
        if p.name in source_parameters(action) and binding[p.name] not in fixed
    ]
    if not free:
        return step
    lifted_unmet = [
        lit
        for lit in action.preconditions
        if lit.atom.predicate != "="
        and not _holds(lit.substitute(binding), state)
        and any(a in free for a in lit.atom.args)
    ]
    if not lifted_unmet:
        return step
    involved = [lit for lit in action.preconditions if any(a in free for a in lit.atom.args)]
    ptype = {p.name: p.type for p in action.parameters}

    def typed(var: str, value: str) -> bool:
        return kb.fits(value, ptype[var])

    # Candidate values of each free parameter: what the positive unmet literals can match in
    # the state, newest first.
    options: dict[str, list[str]] = {}
    for var in free:
        scored: dict[str, int] = {}
        for lit in lifted_unmet:
            if not lit.positive or var not in lit.atom.args:
                continue
            for atom, when in state.items():
                if atom.predicate != lit.atom.predicate or len(atom.args) != len(lit.atom.args):
                    continue
                ok = True
                value = None
                for term, arg in zip(lit.atom.args, atom.args, strict=True):
                    if term == var:
                        value = arg
                    elif term in free:
                        continue
                    elif binding.get(term, term) != arg:
                        ok = False
                        break
                if ok and value is not None:
                    scored[value] = max(scored.get(value, -2), when)
        options[var] = [v for v, _ in sorted(scored.items(), key=lambda kv: (-kv[1], kv[0]))]

    def search(i: int, trial: dict[str, str]) -> dict[str, str] | None:
        if i == len(free):
            # Only what the rebound parameters take part in must hold; the rest is as it was.
            if all(_holds(lit.substitute(trial), state) for lit in involved):
                return trial
            return None
        var = free[i]
        for value in [*options.get(var, []), binding[var]]:
            if not typed(var, value):
                continue
            got = search(i + 1, {**trial, var: value})
            if got is not None:
                return got
        return None

    found = search(0, dict(binding))
    if found is None:
        return step
    return Step(step.action, tuple(found[p.name] for p in action.parameters), step.continuous)


def _holds(lit: Literal, state: Mapping[Atom, int]) -> bool:
    if lit.atom.predicate == "=":
        return (lit.atom.args[0] == lit.atom.args[1]) == lit.positive
    return (lit.atom in state) == lit.positive


def consistent_steps(
    kb: KnowledgeBase,
    steps: Sequence[Step],
    start: frozenset[Atom],
    observed: Mapping[int, Sequence[Literal]] | None = None,
    fixed: Iterable[str] = (),
) -> tuple[list[Step], list[frozenset[Atom]]]:
    """`steps` with source parameters rebound (see `_rebind`; values in `fixed` are never
    replaced), and the model states before each step and after the last. `observed` adds
    the side effects seen after step i (unmodelled, but real) to the tracking."""
    state: dict[Atom, int] = dict.fromkeys(start, -1)
    keep = frozenset(fixed)
    out: list[Step] = []
    states: list[frozenset[Atom]] = []
    for i, step in enumerate(steps):
        step = _rebind(kb, step, state, keep)
        states.append(frozenset(state))
        out.append(step)
        ground = kb.domain.action(step.action).ground(step.args)
        _apply(state, ground.effects, i, ground.universal_deletes)
        _apply(state, (observed or {}).get(i, ()), i)
    states.append(frozenset(state))
    return out, states


class Contradiction(ValueError):
    """A step needs what an earlier step of the same sequence made false."""


def regress(
    kb: KnowledgeBase,
    steps: Sequence[Step],
    observed: Mapping[int, Sequence[Literal]] | None = None,
    volatile: Iterable[str] = (),
) -> list[Literal]:
    """The preconditions of running `steps` in order: each step's preconditions that no earlier
    step set, in order of first need. Raises Contradiction if a step needs a value an earlier
    step set the other way (or two needs disagree), except for atoms of `volatile` predicates:
    the model cannot keep those up to date (a navigation deletes `in-reach` of where it set off
    from, though the robot may still reach it), and the step ran, so the need was met.

    `observed` adds the side effects seen after step i; those at -1 were seen before the first
    step and are claimed by the steps (they hold when the first step starts)."""
    established: dict[Atom, bool] = {lit.atom: lit.positive for lit in (observed or {}).get(-1, ())}
    wiped: list[UniversalDelete] = []
    needed: dict[Atom, bool] = {}
    order: list[Atom] = []
    loose = frozenset(volatile)
    for i, step in enumerate(steps):
        ground = kb.domain.action(step.action).ground(step.args)
        for lit in ground.preconditions:
            atom = lit.atom
            if atom.predicate == "=":
                if not lit.holds_in(frozenset()):
                    raise Contradiction(f"{step}: {lit} is false")
                continue
            value = established.get(atom)
            if value is None and any(u.matches(atom) for u in wiped):
                value = False  # an earlier step's universal delete forgot it
            if value is not None:
                if value != lit.positive and atom.predicate not in loose:
                    raise Contradiction(f"{step} needs {lit}, which an earlier step undid")
                continue
            if atom in needed:
                if needed[atom] != lit.positive:
                    raise Contradiction(f"the sequence needs both {lit} and its negation")
                continue
            needed[atom] = lit.positive
            order.append(atom)
        # deletes before adds (PDDL): a step that deletes and adds an atom leaves it true
        if ground.universal_deletes:
            for atom in list(established) + list(needed):
                if any(u.matches(atom) for u in ground.universal_deletes):
                    established[atom] = False
            wiped.extend(ground.universal_deletes)
        for lit in sorted(ground.effects, key=lambda e: e.positive):
            established[lit.atom] = lit.positive
        for lit in (observed or {}).get(i, ()):
            established[lit.atom] = lit.positive
    return [Literal(a, needed[a]) for a in order]


def touches(
    kb: KnowledgeBase,
    steps: Sequence[Step],
    observed: Mapping[int, Sequence[Literal]] | None = None,
) -> dict[Atom, Touch]:
    """Per atom the sequence sets: first and last value (deletes before adds within a step,
    so an atom a step both deletes and adds ends true). A universal delete sets every atom it
    matches that the sequence set before to false (unchecked: the model forgets it); atoms it
    matches that the sequence never set are `universal_effects`' part. `observed` as for
    `regress`: the side effects at -1 count as set before the first step."""
    out: dict[Atom, Touch] = {
        lit.atom: Touch(lit.positive, lit.positive) for lit in (observed or {}).get(-1, ())
    }
    for i, step in enumerate(steps):
        ground = kb.domain.action(step.action).ground(step.args)
        for atom, t in list(out.items()):
            if ground.wipes(atom):
                out[atom] = Touch(t.first, False, True)
        unchecked = set(ground.unchecked_effects)
        ordered = [lit for lit in ground.effects if not lit.positive]
        ordered += [lit for lit in ground.effects if lit.positive]
        ordered += list((observed or {}).get(i, ()))
        for lit in ordered:
            prev = out.get(lit.atom)
            first = prev.first if prev is not None else lit.positive
            out[lit.atom] = Touch(first, lit.positive, lit in unchecked)
    return out


def universal_effects(kb: KnowledgeBase, steps: Sequence[Step]) -> list[UniversalDelete]:
    """The universal deletes of the steps, ground but for their own variables, each once:
    what running the sequence forgets (every match is false after it unless a later step, or
    the sequence's own net effects, set it again)."""
    out: list[UniversalDelete] = []
    seen: set[tuple[str, tuple[str | None, ...]]] = set()
    for step in steps:
        for u in kb.domain.action(step.action).ground(step.args).universal_deletes:
            own = u.variable_names
            key = (u.atom.predicate, tuple(None if a in own else a for a in u.atom.args))
            if key not in seen:
                seen.add(key)
                out.append(u)
    return out


def net_effects(
    touched: Mapping[Atom, Touch],
    pre: Sequence[Literal],
    universal: Sequence[UniversalDelete] = (),
) -> tuple[list[Literal], list[Literal]]:
    """(effects, unchecked effects) of a sequence: the last value of every atom it changes,
    leaving out atoms whose last value is what the preconditions already require, and atoms
    set and then unset again (or the reverse). With `universal`, the sequence's universal
    deletes (which the action will have too): an atom they match is false after the action
    unless an effect adds it, so a true last value is always an effect, and a false one never
    needs to be."""
    required = {lit.atom: lit.positive for lit in pre}
    effects: list[Literal] = []
    unchecked: list[Literal] = []
    for atom, t in touched.items():
        forgotten = any(u.matches(atom) for u in universal)
        if forgotten:
            if not t.last:
                continue  # the universal delete says it
        elif atom in required:
            if required[atom] == t.last:
                continue
        elif t.first != t.last:
            continue  # an intermediate value: set on the way and undone before the end
        lit = Literal(atom, t.last)
        effects.append(lit)
        if t.unchecked:
            unchecked.append(lit)
    return effects, unchecked


def check_action(
    kb: KnowledgeBase,
    action: Action,
    args: Sequence[str],
    learned_in: frozenset[Atom],
    ignore: Iterable[str] = (),
) -> str | None:
    """Why `action` must not be stored, or None if it may: its ground form (with `args`, the
    objects it was learned with) has contradictory preconditions, a static precondition false in
    `learned_in` (a known state, whose static facts are the world's), or a precondition false
    in `learned_in`, the model's state where it was learned. Predicates in `ignore` (volatile
    ones, absent from observed states) are not tested against `learned_in`."""
    ground = action.ground(tuple(args))
    seen: dict[Atom, bool] = {}
    for lit in ground.preconditions:
        if lit.atom.predicate == "=":
            if not lit.holds_in(learned_in):
                return f"{action.name}: {lit} never holds"
            continue
        if seen.get(lit.atom, lit.positive) != lit.positive:
            return f"{action.name}: needs both {lit} and its negation"
        seen[lit.atom] = lit.positive
    static = static_predicates(kb.domain)
    skip = set(ignore)
    for lit in ground.preconditions:
        if lit.atom.predicate in static and not lit.holds_in(learned_in):
            return f"{action.name}: static precondition {lit} is false"
    for lit in ground.preconditions:
        if lit.atom.predicate in skip or lit.atom.predicate == "=":
            continue
        if not lit.holds_in(learned_in):
            return f"{action.name}: {lit} does not hold where it was learned"
    return None
