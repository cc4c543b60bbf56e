"""PDDL writer: readable domain and problem text for users, and the same for parsing back.

Meta-actions are written as ordinary actions preceded by a comment listing their steps.
Multi-typed objects are declared once per type (the parser reads that back as a union);
`workers.planning` compiles multi-typing away before anything reaches a planner.
"""

from __future__ import annotations

from collections.abc import Iterable

from domains_store.model import (
    ROOT_TYPE,
    Action,
    Domain,
    KnowledgeBase,
    Literal,
    MetaAction,
    Problem,
)


def _conj(literals: Iterable[Literal], indent: str) -> str:
    lits = [str(lit) for lit in literals]
    if not lits:
        return "()"
    if len(lits) == 1:
        return lits[0]
    sep = "\n" + indent + "     "
    return "(and " + sep.join(lits) + ")"


def _requirements(domain: Domain) -> tuple[str, ...]:
    """The requirements the domain actually uses (plus any it declares)."""
    reqs = {":strips"}
    if domain.types:
        reqs.add(":typing")
    for a in domain.all_actions():
        for lit in a.preconditions:
            if lit.atom.predicate == "=":
                reqs.add(":equality")
            elif not lit.positive:
                reqs.add(":negative-preconditions")
    reqs.update(domain.requirements)
    order = (":strips", ":typing", ":negative-preconditions", ":equality")
    return tuple(r for r in order if r in reqs)


def render_action(action: Action, meta: MetaAction | None = None) -> str:
    """One `(:action ...)` block; a meta-action gets a comment with its steps first."""
    lines = []
    if meta is not None:
        lines.append(f"  ; meta-action: {' -> '.join(s.action for s in meta.steps)}")
        if meta.description:
            lines.append(f"  ; {meta.description}")
    params = " ".join(str(p) for p in action.parameters)
    lines.append(f"  (:action {action.name}")
    lines.append(f"    :parameters ({params})")
    lines.append(f"    :precondition {_conj(action.preconditions, '    ')}")
    lines.append(f"    :effect {_conj(action.effects, '    ')})")
    return "\n".join(lines)


def render_domain(domain: Domain, include_meta: bool = True) -> str:
    """The domain as PDDL text; the output parses back to the same domain."""
    out = [f"(define (domain {domain.name})"]
    out.append(f"  (:requirements {' '.join(_requirements(domain))})")
    if domain.types:
        by_parent: dict[str, list[str]] = {}
        for t in domain.types:
            by_parent.setdefault(t.parent, []).append(t.name)
        type_lines = [f"    {' '.join(names)} - {parent}" for parent, names in by_parent.items()]
        out.append("  (:types\n" + "\n".join(type_lines) + ")")
    if domain.constants:
        out.append(
            "  (:constants\n" + "\n".join(f"    {c} - {t}" for c, t in domain.constants) + ")"
        )
    out.append("  (:predicates")
    for p in domain.predicates:
        out.append(f"    {p}")
    out[-1] += ")"
    for a in domain.actions:
        out.append(render_action(a))
    if include_meta:
        for m in domain.meta_actions:
            out.append(render_action(m.action, m))
    out.append(")")
    return "\n".join(out) + "\n"


def render_problem(problem: Problem) -> str:
    """The problem as PDDL text; multi-typed objects are declared once per type."""
    out = [f"(define (problem {problem.name})", f"  (:domain {problem.domain_name})"]
    obj_lines = []
    for obj, types in problem.objects:
        for t in types:
            obj_lines.append(f"    {obj} - {t}" if t != ROOT_TYPE else f"    {obj}")
    out.append("  (:objects\n" + "\n".join(obj_lines) + ")" if obj_lines else "  (:objects)")
    init = sorted(problem.init)
    out.append("  (:init\n" + "\n".join(f"    {a}" for a in init) + ")" if init else "  (:init)")
    out.append(f"  (:goal {_conj(problem.goal, '  ')})")
    out.append(")")
    return "\n".join(out) + "\n"


def render_knowledge(kb: KnowledgeBase) -> str:
    """The user's view of a knowledge base: the domain, then its objects and positions as
    comments (positions are not PDDL; they are what learned position objects stand for)."""
    text = render_domain(kb.domain)
    lines = [text.rstrip("\n"), "", "; objects"]
    for obj, types in kb.objects:
        lines.append(f";   {obj} - {' '.join(types)}")
    if kb.positions:
        lines.append("; positions (world frame, metres)")
        for p in kb.positions:
            x, y, z = p.xyz
            lines.append(f";   {p.name} = ({x:.4f}, {y:.4f}, {z:.4f})")
    return "\n".join(lines) + "\n"
