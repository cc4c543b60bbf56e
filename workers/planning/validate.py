"""A plan validator: simulates a plan on the parsed task, independently of any planner.

It shares nothing with grounding, the SAS+ encoding or Fast Downward: each step's action is
looked up by name, its arguments are checked against the parameter types, its preconditions
are tested on the current state and its effects applied (deletes first, then adds), and at
the end the goal must hold. The cost is the sum of the steps' total-cost increases under a
cost metric, and the number of steps otherwise.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

from domains_store.model import Atom, Domain, Literal, Problem


@dataclass(frozen=True)
class Validation:
    """The verdict on one plan: `valid`, and if not, why (naming the step)."""

    valid: bool
    message: str = ""
    length: int = 0
    cost: int = 0


def _ground(lit: Literal, binding: Mapping[str, str]) -> tuple[bool, str, tuple[str, ...]]:
    return lit.positive, lit.atom.predicate, tuple(binding.get(a, a) for a in lit.atom.args)


def _holds(positive: bool, pred: str, args: tuple[str, ...], state: set[Atom]) -> bool:
    if pred == "=":
        return (args[0] == args[1]) == positive
    return (Atom(pred, args) in state) == positive


def validate_plan(domain: Domain, problem: Problem, plan: Sequence[Sequence[str]]) -> Validation:
    """Check that `plan` (steps `(action, arg, ...)`) is executable from the problem's initial
    state and reaches its goal; return the verdict with the plan's length and cost."""
    objects: dict[str, tuple[str, ...]] = {c: (t,) for c, t in domain.constants}
    for obj, types in problem.objects:
        objects[obj] = tuple(dict.fromkeys((*objects.get(obj, ()), *types)))
    values = {(a.predicate, a.args): v for a, v in problem.function_values}
    h = domain.hierarchy
    state = set(problem.init)
    cost = 0
    for n, step in enumerate(plan, 1):
        if not step:
            return Validation(False, f"step {n} is empty", n - 1, cost)
        name, args = step[0].lower(), tuple(a.lower() for a in step[1:])
        where = f"step {n} ({' '.join((name, *args))})"
        if not domain.has_action(name):
            return Validation(False, f"{where}: unknown action", n - 1, cost)
        action = domain.action(name)
        if len(args) != len(action.parameters):
            return Validation(
                False, f"{where}: takes {len(action.parameters)} arguments", n - 1, cost
            )
        for p, obj in zip(action.parameters, args, strict=True):
            obj_types = objects.get(obj)
            if obj_types is None:
                return Validation(False, f"{where}: unknown object {obj}", n - 1, cost)
            if not any(h.known(t) and h.is_subtype(t, p.type) for t in obj_types):
                return Validation(False, f"{where}: {obj} is not a {p.type}", n - 1, cost)
        binding = {p.name: a for p, a in zip(action.parameters, args, strict=True)}
        for lit in action.preconditions:
            positive, pred, gargs = _ground(lit, binding)
            if not _holds(positive, pred, gargs, state):
                text = f"({' '.join((pred, *gargs))})"
                return Validation(
                    False,
                    f"{where}: precondition {text if positive else f'(not {text})'} is false",
                    n - 1,
                    cost,
                )
        effects = [_ground(lit, binding) for lit in action.effects]
        for u in action.universal_deletes:
            wipe = u.substitute(binding)
            state.difference_update([a for a in state if wipe.matches(a)])
        for positive, pred, gargs in effects:
            if not positive:
                state.discard(Atom(pred, gargs))
        for positive, pred, gargs in effects:
            if positive:
                state.add(Atom(pred, gargs))
        if not problem.minimize_cost:
            cost += 1
        elif action.cost is not None:
            if action.cost.function:
                key = (action.cost.function, tuple(binding.get(a, a) for a in action.cost.args))
                if key not in values:
                    return Validation(
                        False,
                        f"{where}: cost ({' '.join((key[0], *key[1]))}) has no value",
                        n,
                        cost,
                    )
                cost += values[key]
            else:
                cost += action.cost.constant
    for lit in problem.goal:
        positive, pred, gargs = _ground(lit, {})
        if not _holds(positive, pred, gargs, state):
            return Validation(False, f"goal {lit} is false after the plan", len(plan), cost)
    return Validation(True, "", len(plan), cost)
