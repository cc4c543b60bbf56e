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


def fluent_predicates(domain: Domain) -> frozenset[str]:
    """Predicates that appear in some action's effects."""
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


def _static_ok(lit: Literal, binding: dict[str, str], static: frozenset[Atom]) -> bool:
    atom = lit.atom.substitute(binding)
    if atom.predicate == "=":
        return (atom.args[0] == atom.args[1]) == lit.positive
    return (atom in static) == lit.positive


def _bindings(
    action: Action,
    meta: MetaAction | None,
    by_type: dict[str, tuple[str, ...]],
    fluent: frozenset[str],
    static: frozenset[Atom],
) -> Iterator[dict[str, str]]:
    """Type-correct bindings of `action` whose static preconditions hold.

    Backtracking over parameters in declaration order; each static precondition is checked as
    soon as all its variables are bound, which keeps the enumeration small.
    """
    params = action.parameters
    checks: list[list[Literal]] = [[] for _ in params]
    position = {p.name: i for i, p in enumerate(params)}
    for lit in action.preconditions:
        if lit.atom.predicate != "=" and lit.atom.predicate in fluent:
            continue
        if params:
            vars_ = [position[a] for a in lit.atom.args if a in position]
            checks[max(vars_) if vars_ else 0].append(lit)
    # Learned position parameters may only take the recorded values (a learned place position
    # is known to work with the objects it was learned with, nothing more).
    allowed: list[dict[str, str]] = [dict(p) for p in meta.parameterizations] if meta else []

    binding: dict[str, str] = {}

    def rec(i: int) -> Iterator[dict[str, str]]:
        if i == len(params):
            if allowed and not any(all(binding.get(k) == v for k, v in p.items()) for p in allowed):
                return
            yield dict(binding)
            return
        p = params[i]
        for obj in by_type.get(p.type, ()):
            binding[p.name] = obj
            if all(_static_ok(lit, binding, static) for lit in checks[i]):
                yield from rec(i + 1)
        binding.pop(p.name, None)

    if not params:
        static_pre = [
            lit
            for lit in action.preconditions
            if lit.atom.predicate == "=" or lit.atom.predicate not in fluent
        ]
        if all(_static_ok(lit, {}, static) for lit in static_pre):
            yield {}
        return
    yield from rec(0)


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
    atoms: dict[Atom, int] = {}

    def idx(atom: Atom) -> int:
        if atom not in atoms:
            atoms[atom] = len(atoms)
        return atoms[atom]

    ops: list[GroundOperator] = []
    metas = {m.name: m for m in domain.meta_actions}
    for action in domain.all_actions():
        for binding in _bindings(action, metas.get(action.name), by_type, fluent, static):
            pre_pos: list[int] = []
            pre_neg: list[int] = []
            for lit in action.preconditions:
                if lit.atom.predicate == "=" or lit.atom.predicate not in fluent:
                    continue
                (pre_pos if lit.positive else pre_neg).append(idx(lit.atom.substitute(binding)))
            if set(pre_pos) & set(pre_neg):
                continue
            add = sorted(
                {idx(lit.atom.substitute(binding)) for lit in action.effects if lit.positive}
            )
            # Deletes first, then adds: an atom both deleted and added ends up true.
            delete = sorted(
                {idx(lit.atom.substitute(binding)) for lit in action.effects if not lit.positive}
                - set(add)
            )
            args = tuple(binding[p.name] for p in action.parameters)
            ops.append(
                GroundOperator(
                    action.name,
                    args,
                    tuple(sorted(set(pre_pos))),
                    tuple(sorted(set(pre_neg))),
                    tuple(add),
                    tuple(delete),
                )
            )
    return GroundTask(tuple(atoms), tuple(ops), static, fluent)
