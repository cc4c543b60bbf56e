"""Planner input for PDDL-reading planners: multi-typing and parameterizations compiled away.

Fast Downward's translator wants one type per object. When any object carries several types,
types become unary predicates (`is--T`), every typed parameter becomes an untyped one with an
`is--T` precondition, and every object gets `is--T` for each of its types and their ancestors
(and for each `either` type that contains one of them).
A meta-action restricted to recorded parameterizations gets a static `allowed--NAME` predicate
over those parameters. Names with `--` cannot clash with ours, which never contain it.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from dataclasses import replace

from domains_store.model import (
    ROOT_TYPE,
    Action,
    Atom,
    Domain,
    Literal,
    Param,
    Predicate,
    Problem,
)
from domains_store.pddl_render import render_domain, render_problem
from workers.planning.base import PlanningTask


def _type_pred(t: str) -> str:
    return f"is--{t}"


def compile_task(task: PlanningTask, untyped: bool = False) -> tuple[Domain, Problem]:
    """An equivalent (domain, problem) pair with single-typed objects and no parameterizations
    (with `untyped`, no types at all: every type becomes a predicate)."""
    domain = task.domain
    multi = untyped or _needs_type_predicates(task)
    init = set(task.init)
    extra_preds: list[Predicate] = []
    actions: list[Action] = []
    for action in domain.all_actions():
        compiled, allowed, atoms = _compile_action(action, domain, multi)
        actions.append(compiled)
        if allowed is not None:
            extra_preds.append(allowed)
        init.update(atoms)
    if multi:
        new_domain, objects, type_atoms = _untyped_domain(task, actions, extra_preds)
        init.update(type_atoms)
    else:
        new_domain = Domain(
            domain.name,
            domain.types,
            domain.predicates + tuple(extra_preds),
            tuple(actions),
            (),
            domain.constants,
            (),
            functions=domain.functions,
            unions=domain.unions,
        )
        # Constants are declared by the domain; don't declare them again as objects.
        consts = {c for c, _ in domain.constants}
        objects = tuple((o, ts) for o, ts in task.objects if o not in consts)
    problem = Problem(
        "task",
        domain.name,
        objects,
        frozenset(init),
        task.goal,
        task.function_values,
        task.minimize_cost,
    )
    return new_domain, problem


def _needs_type_predicates(task: PlanningTask) -> bool:
    """True if some object of `task` has several types or some action parameter a union
    type: Fast Downward takes `either` only in predicate declarations, so union-typed
    parameters are compiled away like multi-typing."""
    domain = task.domain
    unions = {u for u, _ in domain.unions}
    return any(len(types) > 1 for _, types in task.objects) or any(
        p.type in unions for a in domain.all_actions() for p in a.parameters
    )


def _compile_action(
    action: Action, domain: Domain, multi: bool
) -> tuple[Action, Predicate | None, list[Atom]]:
    """`action` as the planner gets it: with `multi`, its parameters untyped and their types
    checked by `is--T` preconditions (universal deletes' variables untyped too); restricted
    to the recorded parameterizations of its meta-action, if it has any, by an
    `allowed--NAME` precondition. Returns the action, the `allowed--NAME` predicate (None if
    there is none) and its atoms for the initial state (the parameterizations that bind all
    of its parameters)."""
    pre = list(action.preconditions)
    params = list(action.parameters)
    if multi:
        pre = [
            Literal(Atom(_type_pred(p.type), (p.name,))) for p in params if p.type != ROOT_TYPE
        ] + pre
        params = [Param(p.name) for p in params]
        universal = tuple(
            replace(u, variables=tuple(Param(v.name) for v in u.variables))
            for u in action.universal_deletes
        )
    else:
        universal = action.universal_deletes
    allowed: Predicate | None = None
    atoms: list[Atom] = []
    meta = domain.meta_action(action.name)
    if meta is not None and meta.parameterizations:
        keys = sorted({k for p in meta.parameterizations for k, _ in p})
        pname = f"allowed--{action.name}"
        allowed = Predicate(pname, tuple(Param(k) for k in keys))
        pre.append(Literal(Atom(pname, tuple(keys))))
        for p in meta.parameterizations:
            d = dict(p)
            if all(k in d for k in keys):
                atoms.append(Atom(pname, tuple(d[k] for k in keys)))
    compiled = replace(
        action,
        parameters=tuple(params),
        preconditions=tuple(pre),
        unchecked_effects=(),
        universal_deletes=universal,
    )
    return compiled, allowed, atoms


def _untyped_domain(
    task: PlanningTask, actions: Sequence[Action], extra_preds: Sequence[Predicate]
) -> tuple[Domain, tuple[tuple[str, tuple[str, ...]], ...], set[Atom]]:
    """The untyped domain of `task` (every type and union an `is--T` predicate, the
    constants untyped, `actions` and `extra_preds` as compiled), its objects (all of the root
    type, the domain's constants left out) and the `is--T` atoms of every object for each of
    its types, their ancestors and the unions that contain one of them."""
    domain = task.domain
    h = domain.hierarchy
    types = {t.name for t in domain.types}
    for _, ts in task.objects:
        types.update(ts)
    preds = [Predicate(p.name, tuple(Param(x.name) for x in p.params)) for p in domain.predicates]
    preds += [Predicate(_type_pred(t), (Param("?x"),)) for t in sorted(types) if t != ROOT_TYPE]
    preds += [Predicate(_type_pred(u), (Param("?x"),)) for u, _ in domain.unions]
    atoms: set[Atom] = set()
    for o, ts in task.objects:
        for t in ts:
            for anc in h.ancestors(t) if h.known(t) else (t,):
                if anc != ROOT_TYPE:
                    atoms.add(Atom(_type_pred(anc), (o,)))
        for u, _ in domain.unions:
            if any(h.known(t) and h.is_subtype(t, u) for t in ts):
                atoms.add(Atom(_type_pred(u), (o,)))
    # Constants stay the domain's (actions may name them), untyped like everything else.
    consts = {c for c, _ in domain.constants}
    new_domain = Domain(
        domain.name,
        (),
        tuple(preds) + tuple(extra_preds),
        tuple(actions),
        (),
        tuple((c, ROOT_TYPE) for c, _ in domain.constants),
        (),
        functions=tuple(
            Predicate(f.name, tuple(Param(x.name) for x in f.params)) for f in domain.functions
        ),
    )
    objects = tuple((o, (ROOT_TYPE,)) for o, _ in task.objects if o not in consts)
    return new_domain, objects, atoms


def compile_strips(task: PlanningTask) -> tuple[Domain, Problem]:
    """An equivalent untyped STRIPS pair for planners that read no universal effects: each
    `(forall (?x - t) (not (p ?x ...)))` becomes one delete per object that can fill `p`'s
    parameter there, so those objects become constants of the domain (the domain is then
    this problem's own)."""
    domain, problem = compile_task(task, untyped=True)
    if not any(a.universal_deletes for a in domain.actions):
        return domain, problem
    h = task.domain.hierarchy
    types = dict(task.objects)
    declared = {p.name: p for p in task.domain.predicates}

    def fits(obj: str, type_name: str) -> bool:
        return any(h.known(t) and h.is_subtype(t, type_name) for t in types.get(obj, ()))

    names = [o for o, _ in task.objects]
    used: set[str] = set()
    actions: list[Action] = []
    for action in domain.actions:
        if not action.universal_deletes:
            actions.append(action)
            continue
        deletes = list(action.effects)
        for u in action.universal_deletes:
            params = declared[u.atom.predicate].params
            pools = []
            for term, prm in zip(u.atom.args, params, strict=True):
                if term in u.variable_names:
                    pools.append([o for o in names if fits(o, prm.type)])
                else:
                    pools.append([term])
            for combo in itertools.product(*pools):
                binding = dict(zip(u.atom.args, combo, strict=True))
                if not all(binding.get(t, t) == c for t, c in zip(u.atom.args, combo, strict=True)):
                    continue  # a variable used twice takes one value
                used.update(
                    c for t, c in zip(u.atom.args, combo, strict=True) if t in u.variable_names
                )
                lit = Literal(Atom(u.atom.predicate, combo), False)
                if lit not in deletes:
                    deletes.append(lit)
        actions.append(replace(action, effects=tuple(deletes), universal_deletes=()))
    consts = {c for c, _ in domain.constants}
    new_consts = tuple((o, ROOT_TYPE) for o in names if o in used and o not in consts)
    domain = replace(domain, actions=tuple(actions), constants=domain.constants + new_consts)
    moved = {o for o, _ in new_consts}
    problem = replace(
        problem, objects=tuple((o, ts) for o, ts in problem.objects if o not in moved)
    )
    return domain, problem


def planner_pddl(task: PlanningTask, strips: bool = False) -> tuple[str, str]:
    """(domain text, problem text) for a PDDL-reading planner (with `strips`, without
    universal effects: `compile_strips`)."""
    if not task.goal:
        raise ValueError("a planning task needs a goal")
    domain, problem = compile_strips(task) if strips else compile_task(task)
    return render_domain(domain, include_meta=False), render_problem(problem)
