"""Grounding: every type-correct instantiation of every action, pruned by static facts.

A grounding depends on the domain, the objects and the static facts (atoms of predicates no
action changes); it does not depend on the fluent part of the initial state or on the goal.
Sequence completion changes only those, so one grounding serves thousands of planner calls.
"""

from __future__ import annotations

import functools
from collections.abc import Iterator
from dataclasses import dataclass

from domains_store.model import Action, Atom, Domain, Literal, MetaAction, TypeHierarchy


@dataclass(frozen=True)
class GroundOperator:
    """A ground action over fluent atoms, given as indices into `GroundTask.atoms`."""

    name: str
    args: tuple[str, ...]
    pre_pos: tuple[int, ...]
    pre_neg: tuple[int, ...]
    add: tuple[int, ...]
    delete: tuple[int, ...]


@dataclass(frozen=True)
class GroundTask:
    """The ground operators of a (domain, objects, static facts) triple.

    `atoms` are the fluent atoms mentioned by some operator; `static` are the static facts that
    held when grounding, and `fluent_predicates` tells which atoms can change.
    """

    atoms: tuple[Atom, ...]
    operators: tuple[GroundOperator, ...]
    static: frozenset[Atom]
    fluent_predicates: frozenset[str]

    @functools.cached_property
    def index(self) -> dict[Atom, int]:
        return {a: i for i, a in enumerate(self.atoms)}

    @functools.cached_property
    def achievable(self) -> frozenset[int]:
        """Atoms some operator adds."""
        return frozenset(i for op in self.operators for i in op.add)

    @functools.cached_property
    def deletable(self) -> frozenset[int]:
        """Atoms some operator deletes."""
        return frozenset(i for op in self.operators for i in op.delete)


@functools.lru_cache(maxsize=64)
def fluent_predicates(domain: Domain) -> frozenset[str]:
    """Predicates that appear in some action's effects (memoised: asked on every planner call
    and every fill)."""
    return frozenset(lit.atom.predicate for a in domain.all_actions() for lit in a.effects)


def split_static(domain: Domain, state: frozenset[Atom]) -> tuple[frozenset[Atom], frozenset[Atom]]:
    """Split a state into (static facts, fluent facts) for `domain`."""
    fluent = fluent_predicates(domain)
    static = frozenset(a for a in state if a.predicate not in fluent)
    return static, frozenset(state - static)


def _objects_by_type(
    objects: tuple[tuple[str, tuple[str, ...]], ...], hierarchy: TypeHierarchy
) -> dict[str, tuple[str, ...]]:
    by_type: dict[str, set[str]] = {}
    for obj, types in objects:
        for t in types:
            for anc in hierarchy.ancestors(t) if hierarchy.known(t) else (t, "object"):
                by_type.setdefault(anc, set()).add(obj)
    return {t: tuple(sorted(objs)) for t, objs in by_type.items()}


#: A literal template: (predicate, positive, args) where an int arg is a parameter index and
#: a str arg an object name. Grounding works on these tuples, not on Atom objects, because it
#: is on the planner's hot path (one grounding per sample with fresh positions).
_Template = tuple[str, bool, tuple[int | str, ...]]


def _template(lit: Literal, position: dict[str, int]) -> _Template:
    return (
        lit.atom.predicate,
        lit.positive,
        tuple(position.get(a, a) if a.startswith("?") else a for a in lit.atom.args),
    )


def _inst(args: tuple[int | str, ...], values: list[str]) -> tuple[str, ...]:
    return tuple(values[a] if isinstance(a, int) else a for a in args)


def _bindings(
    action: Action,
    meta: MetaAction | None,
    by_type: dict[str, tuple[str, ...]],
    fluent: frozenset[str],
    static: set[tuple[str, tuple[str, ...]]],
) -> Iterator[list[str]]:
    """Type-correct bindings (values in parameter order) of `action` whose static and
    equality preconditions hold.

    Backtracking over parameters in declaration order; each static precondition is checked as
    soon as all its variables are bound, which keeps the enumeration small.
    """
    params = action.parameters
    position = {p.name: i for i, p in enumerate(params)}
    checks: list[list[_Template]] = [[] for _ in range(max(1, len(params)))]
    for lit in action.preconditions:
        if lit.atom.predicate != "=" and lit.atom.predicate in fluent:
            continue
        vars_ = [position[a] for a in lit.atom.args if a in position]
        checks[max(vars_) if vars_ else 0].append(_template(lit, position))
    # Learned position parameters may only take the recorded values (a learned place position
    # is known to work with the objects it was learned with, nothing more).
    allowed: list[dict[int, str]] = (
        [{position[k]: v for k, v in p if k in position} for p in meta.parameterizations]
        if meta
        else []
    )
    values: list[str] = [""] * len(params)

    def ok(t: _Template) -> bool:
        pred, positive, targs = t
        args = _inst(targs, values)
        if pred == "=":
            return (args[0] == args[1]) == positive
        return ((pred, args) in static) == positive

    def rec(i: int, alive: list[dict[int, str]]) -> Iterator[list[str]]:
        if i == len(params):
            yield list(values)
            return
        for obj in by_type.get(params[i].type, ()):
            # A recorded parameterization prunes as soon as a parameter it fixes is bound.
            still = [p for p in alive if p.get(i, obj) == obj] if allowed else alive
            if allowed and not still:
                continue
            values[i] = obj
            if all(ok(t) for t in checks[i]):
                yield from rec(i + 1, still)

    if not params:
        if all(ok(t) for t in checks[0]):
            yield []
        return
    yield from rec(0, allowed)


def ground(
    domain: Domain,
    objects: tuple[tuple[str, tuple[str, ...]], ...],
    static: frozenset[Atom],
) -> GroundTask:
    """Ground every action of `domain` over `objects`, keeping those whose static
    preconditions hold in `static`. Operators with contradictory preconditions are dropped."""
    return _ground_cached(domain, objects, static)


@functools.lru_cache(maxsize=64)
def _ground_cached(
    domain: Domain,
    objects: tuple[tuple[str, tuple[str, ...]], ...],
    static: frozenset[Atom],
) -> GroundTask:
    fluent = fluent_predicates(domain)
    by_type = _objects_by_type(objects, domain.hierarchy)
    static_set = {(a.predicate, a.args) for a in static}
    atoms: dict[tuple[str, tuple[str, ...]], int] = {}

    def idx(pred: str, args: tuple[str, ...]) -> int:
        key = (pred, args)
        i = atoms.get(key)
        if i is None:
            i = atoms[key] = len(atoms)
        return i

    ops: list[GroundOperator] = []
    metas = {m.name: m for m in domain.meta_actions}
    for action in domain.all_actions():
        position = {p.name: i for i, p in enumerate(action.parameters)}
        pre_t = [
            _template(lit, position)
            for lit in action.preconditions
            if lit.atom.predicate != "=" and lit.atom.predicate in fluent
        ]
        eff_t = [_template(lit, position) for lit in action.effects]
        for values in _bindings(action, metas.get(action.name), by_type, fluent, static_set):
            pre_pos = {idx(p, _inst(a, values)) for p, positive, a in pre_t if positive}
            pre_neg = {idx(p, _inst(a, values)) for p, positive, a in pre_t if not positive}
            if pre_pos & pre_neg:
                continue
            add = {idx(p, _inst(a, values)) for p, positive, a in eff_t if positive}
            # Deletes first, then adds: an atom both deleted and added ends up true.
            delete = {idx(p, _inst(a, values)) for p, positive, a in eff_t if not positive} - add
            ops.append(
                GroundOperator(
                    action.name,
                    tuple(values),
                    tuple(sorted(pre_pos)),
                    tuple(sorted(pre_neg)),
                    tuple(sorted(add)),
                    tuple(sorted(delete)),
                )
            )
    atom_list = tuple(Atom.trusted(p, a) for p, a in atoms)
    return GroundTask(atom_list, tuple(ops), static, fluent)
