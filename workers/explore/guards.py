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


def with_guard(kb: KnowledgeBase, name: str, lit: Literal) -> KnowledgeBase:
    """`kb` with `lit` added to the preconditions of its meta-action `name`."""
    meta = kb.domain.meta_action(name)
    assert meta is not None
    action = replace(meta.action, preconditions=(*meta.action.preconditions, lit))
    return replace(kb, domain=kb.domain.with_meta_action(replace(meta, action=action)))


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
        out = with_guard(out, name, lit)
        guarded.append(name)
        log.info("guarded %s with %s", name, lit)
    return (out, guarded) if guarded else None


#: (plan, the model's initial state it was made from)
PlannedGoal = tuple[Sequence[tuple[str, ...]], frozenset[Atom]]


def confine_new_actions(
    candidate: KnowledgeBase,
    base: KnowledgeBase,
    verified: Sequence[PlannedGoal],
    broken: PlannedGoal,
    volatile: Iterable[str] = (),
) -> tuple[KnowledgeBase, list[str]] | None:
    """`candidate` with each action it learned (absent from or changed since `base`) that the
    plan of a goal it broke (`broken`) uses kept from that plan: guarded by a literal that holds
    before each of the action's uses in the `verified` plans (the new goal's) and not before
    its use in the broken one, or, if no verified plan uses it, left out (the new goal does not
    need it). The planner then plans the broken goal as before, with what `base` knew. Returns
    the knowledge and what was done (`guarded <name> with <literal>`, `dropped <name>`); None
    if nothing could be done.

    Learned from one situation, a new action can apply by the model where it does not work:
    one learned with both containers open applies by the model where a lid still covers one."""
    plan, init = broken
    new = [
        name
        for name in dict.fromkeys(s[0] for s in plan)
        if candidate.domain.meta_action(name) is not None
        and (
            not base.domain.has_action(name)
            or base.domain.action(name) != candidate.domain.action(name)
        )
    ]
    predicates = guard_predicates(candidate, volatile)
    out = candidate
    done: list[str] = []
    for name in new:
        action = candidate.domain.action(name)
        good = [u for p, i in verified for u in uses(candidate, p, i, name)]
        if not good:
            if base.domain.has_action(name):
                continue  # a changed old action: keep_both's to repair
            kept = tuple(m for m in out.domain.meta_actions if m.name != name)
            out = replace(out, domain=replace(out.domain, meta_actions=kept))
            done.append(f"dropped {name}")
            continue
        bad = uses(candidate, plan, init, name)
        lit = guard_literal(candidate, action, good, bad, predicates)
        if lit is None:
            continue
        out = with_guard(out, name, lit)
        done.append(f"guarded {name} with {lit}")
    if done:
        log.info("confined new actions: %s", "; ".join(done))
    return (out, done) if done else None


def refute_counterexample(
    candidate: KnowledgeBase,
    base: KnowledgeBase,
    verified: Sequence[PlannedGoal],
    counter: PlannedGoal,
    failed_at: int,
    volatile: Iterable[str] = (),
) -> tuple[KnowledgeBase, list[str]] | None:
    """`candidate` that no longer admits `counter`, a plan another planner made with it that
    failed at step `failed_at` (or, at `len(plan)`, ended without the goal): the meta-action of
    the failing step, or else of the nearest step before it, gets the precondition its use
    there lacked, a literal over its parameters that holds before each of its uses in the
    `verified` plans (the robot's own, which succeeded) and not before that use; a meta-action
    new since `base` that no verified plan uses is left out instead (nothing known needs it). Basic
    actions are the scene's skills and are never changed here. Returns the knowledge and what
    was done; None if no step of the plan could be told apart (the candidate is rejected)."""
    plan, init = counter
    predicates = guard_predicates(candidate, volatile)
    states = [init]
    for step in plan:
        states.append(candidate.domain.action(step[0]).ground(tuple(step[1:])).apply(states[-1]))
    last = min(failed_at, len(plan) - 1)
    for j in range(last, -1, -1):
        name = plan[j][0]
        meta = candidate.domain.meta_action(name)
        if meta is None:
            continue
        action = meta.action
        good = [u for p, i in verified for u in uses(candidate, p, i, name)]
        if not good and not base.domain.has_action(name):
            kept = tuple(m for m in candidate.domain.meta_actions if m.name != name)
            out = replace(candidate, domain=replace(candidate.domain, meta_actions=kept))
            return out, [f"dropped {name}"]
        bad = [(action.binding(plan[j][1:]), states[j])]
        lit = guard_literal(candidate, action, good, bad, predicates)
        if lit is None:
            continue
        log.info("counterexample at step %d: guarded %s with %s", j, name, lit)
        return with_guard(candidate, name, lit), [f"guarded {name} with {lit}"]
    return None
