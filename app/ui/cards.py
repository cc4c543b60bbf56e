"""A knowledge base's learned meta-actions as cards: what each expands to, its typed
parameters, preconditions and effects in PDDL, the goal it was learned for and the learned
positions it uses; and the goals the knowledge is known to reach."""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Any

from domains_store.model import HiddenValue, KnowledgeBase, MetaAction, MetaStep
from domains_store.pddl_render import render_action

#: `workers.explore.extension` describes what it learned as "extension N: learned for GOAL"
_LEARNED_FOR = re.compile(r"learned for (.+)$")


@dataclass(frozen=True)
class Card:
    name: str
    steps: tuple[str, ...]  # each "(skill arg ...)", parameters as ?names
    parameters: tuple[tuple[str, str], ...]  # (name, type)
    preconditions: tuple[str, ...]
    effects: tuple[str, ...]
    learned_for: str
    description: str
    positions: tuple[tuple[str, tuple[float, ...]], ...]
    parameterizations: int
    pddl: str
    #: executions of this definition in jobs: reached its effects, failed, the newest ones
    evidence_ok: int = 0
    evidence_failed: int = 0
    executions: tuple[dict[str, Any], ...] = ()


@dataclass(frozen=True)
class GoalView:
    goal: str
    variant: str
    how: str


def _value(v: HiddenValue) -> str:
    if isinstance(v, tuple):
        return "(" + ", ".join(f"{x:g}" for x in v) + ")"
    if isinstance(v, float):
        return f"{v:g}"
    return str(v)


def _step(kb: KnowledgeBase, step: MetaStep) -> str:
    """The step as a call: bound parameters as the meta-action's ?names, hidden values as
    found in exploration."""
    bound, hidden = dict(step.bindings), dict(step.hidden)
    if not kb.domain.has_action(step.action):
        return f"({step.action} ...)"
    args = []
    for p in kb.domain.action(step.action).parameters:
        if p.name in bound:
            args.append(bound[p.name])
        elif p.name in hidden:
            args.append(_value(hidden[p.name]))
        else:
            args.append("?")
    return "(" + " ".join((step.action, *args)) + ")"


def _positions(kb: KnowledgeBase, meta: MetaAction) -> tuple[tuple[str, tuple[float, ...]], ...]:
    """The learned positions the meta-action is tied to (parameterizations, hidden values)."""
    names: list[str] = []
    for binding in meta.parameterizations:
        names += [value for _, value in binding]
    for step in meta.steps:
        names += [v for _, v in step.hidden if isinstance(v, str)]
    index = kb.position_index
    seen: dict[str, tuple[float, ...]] = {}
    for n in names:
        if n in index and n not in seen:
            seen[n] = tuple(index[n].xyz)
    return tuple(seen.items())


def cards(kb: KnowledgeBase, evidence: dict[str, dict[str, Any]] | None = None) -> list[Card]:
    """One card per meta-action of `kb`, in the order they were learned, with its `evidence`
    (`domains_store.db.evidence.evidence_of`) if given."""
    out = []
    evidence = evidence or {}
    unions = dict(kb.domain.unions)
    for meta in kb.domain.meta_actions:
        a = meta.action
        found = _LEARNED_FOR.search(meta.description)
        out.append(
            Card(
                name=a.name,
                steps=tuple(_step(kb, s) for s in meta.steps),
                parameters=tuple((p.name, p.type) for p in a.parameters),
                preconditions=tuple(str(lit) for lit in a.preconditions),
                effects=tuple(str(u) for u in a.universal_deletes)
                + tuple(str(lit) for lit in a.effects),
                learned_for=found.group(1) if found else "",
                description=meta.description,
                positions=_positions(kb, meta),
                parameterizations=len(meta.parameterizations),
                pddl=render_action(a, meta, unions),
                evidence_ok=int(evidence.get(a.name, {}).get("ok", 0)),
                evidence_failed=int(evidence.get(a.name, {}).get("failed", 0)),
                executions=tuple(evidence.get(a.name, {}).get("executions", ())),
            )
        )
    return out


def goals(kb: KnowledgeBase) -> list[GoalView]:
    """The goals the knowledge is known to reach by planning (its goal records)."""
    return [GoalView(g.goal_text, g.variant, g.how) for g in kb.goals]
