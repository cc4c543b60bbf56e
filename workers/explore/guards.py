"""Situation guards: a learned action that failed in a new situation gets a precondition that
held wherever it was verified and does not hold there.

Exploration learns from one situation at a time, so by the model a learned action can apply
where it fails: the cube it puts away lies under a lid it never had to lift. Once exploration
has found what works in the new situation, each learned action of the failed plan (from the
failing step on) is guarded: among the literals over the action's parameters, the first that
holds in the model's state before every verified use of the action (the plans of the goals the
knowledge records) and is false before its use in the failed plan becomes a precondition. The
verified plans stay valid; the failed one can no longer be planned, so the planner turns to
what was learned for the new situation.
"""

from __future__ import annotations

import itertools
import logging
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import replace

from domains_store.model import Action, Atom, KnowledgeBase, Literal

log = logging.getLogger(__name__)

#: (binding of the action's parameters, the model's state before the step)
Use = tuple[dict[str, str], frozenset[Atom]]


def uses(
    kb: KnowledgeBase, plan: Sequence[tuple[str, ...]], init: frozenset[Atom], name: str
) -> list[Use]:
    """Every step of `plan` that applies action `name`, with its binding and the model's state
    before it (the plan applied to `init` with `kb`'s actions)."""
    out: list[Use] = []
    state = init
    for step in plan:
        action = kb.domain.action(step[0])
        if step[0] == name:
            out.append((action.binding(step[1:]), state))
        state = action.ground(tuple(step[1:])).apply(state)
    return out


def candidate_literals(
    kb: KnowledgeBase, action: Action, predicates: Iterable[str]
) -> list[Literal]:
    """Literals over `action`'s parameters, of `predicates`, with argument types that fit:
    positive ones first, then negative ones, each in a stable order."""
    h = kb.domain.hierarchy
    params = action.parameters
    out: list[Literal] = []
    for pred in kb.domain.predicates:
        if pred.name not in predicates:
            continue
        slots = []
        for p in pred.params:
            slots.append(
                [
                    a.name
                    for a in params
                    if h.known(a.type) and h.known(p.type) and h.is_subtype(a.type, p.type)
                ]
            )
        for args in itertools.product(*slots):
            if len(set(args)) == len(args):
                out.append(Literal(Atom(pred.name, tuple(args)), True))
    return out + [lit.negate() for lit in out]


def guard_literal(
    kb: KnowledgeBase,
    action: Action,
    good: Sequence[Use],
    bad: Sequence[Use],
    predicates: Iterable[str],
) -> Literal | None:
    """The first candidate literal that holds before every `good` use and before no `bad` one
    (None if there is none, or nothing to tell apart)."""
    if not good or not bad:
        return None
    have = set(action.preconditions)
    for lit in candidate_literals(kb, action, predicates):
        if lit in have:
            continue
        if all(lit.substitute(b).holds_in(s) for b, s in good) and not any(
            lit.substitute(b).holds_in(s) for b, s in bad
        ):
            return lit
    return None


def guard_predicates(kb: KnowledgeBase, volatile: Iterable[str]) -> list[str]:
    """The predicates a guard may use: all but the volatile ones (a fact no action changes
    can tell situations apart as well as any)."""
    skip = set(volatile)
    return [p.name for p in kb.domain.predicates if p.name not in skip]


def guard_actions(
    candidate: KnowledgeBase,
    base: KnowledgeBase,
    failed_plan: Sequence[tuple[str, ...]],
    failed_init: frozenset[Atom],
    failed_at: int,
    verified: Mapping[str, Sequence[Use]],
    volatile: Iterable[str] = (),
) -> tuple[KnowledgeBase, list[str]] | None:
    """`candidate` with a guard on each learned action of `failed_plan` from `failed_at` on
    that `verified` (action name -> its verified uses) can tell apart from its use there; the
    names guarded. None if no action could be guarded."""
    predicates = guard_predicates(base, volatile)
    names: list[str] = []
    for step in failed_plan[failed_at:]:
        name = step[0]
        if name in names or base.domain.meta_action(name) is None:
            continue
        if candidate.domain.meta_action(name) is None:
            continue
        names.append(name)
    out = candidate
    guarded: list[str] = []
    for name in names:
        action = base.domain.action(name)
        bad = [u for u in uses(base, failed_plan, failed_init, name)]
        lit = guard_literal(base, action, verified.get(name, ()), bad, predicates)
        if lit is None:
            continue
        meta = out.domain.meta_action(name)
        assert meta is not None
        new_action = replace(meta.action, preconditions=(*meta.action.preconditions, lit))
        out = replace(out, domain=out.domain.with_meta_action(replace(meta, action=new_action)))
        guarded.append(name)
        log.info("guarded %s with %s", name, lit)
    return (out, guarded) if guarded else None
