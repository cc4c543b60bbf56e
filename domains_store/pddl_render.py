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
    Param,
    Problem,
)


def _conj(literals: Iterable[Literal], indent: str) -> str:
    return _conj_text([str(lit) for lit in literals], indent)


def _requirements(domain: Domain) -> tuple[str, ...]:
    """The requirements the domain actually uses (plus any it declares)."""
    reqs = {":strips"}
    if domain.types or domain.unions:
        reqs.add(":typing")
    if domain.has_costs or domain.functions:
        reqs.add(":action-costs")
    for a in domain.all_actions():
        for lit in a.preconditions:
            if lit.atom.predicate == "=":
                reqs.add(":equality")
            elif not lit.positive:
                reqs.add(":negative-preconditions")
        if a.universal_deletes:
            # PDDL puts universal effects under :conditional-effects (they take no condition
            # here, but a planner that reads requirements looks for this one)
            reqs.add(":conditional-effects")
    reqs.update(domain.requirements)
    order = (
        ":strips",
        ":typing",
        ":negative-preconditions",
        ":equality",
        ":conditional-effects",
        ":action-costs",
    )
    return tuple(r for r in order if r in reqs)


def _params(params: Iterable[Param], unions: dict[str, tuple[str, ...]]) -> str:
    out = []
    for p in params:
        members = unions.get(p.type)
        out.append(f"{p.name} - (either {' '.join(members)})" if members else str(p))
    return " ".join(out)


def render_action(
    action: Action,
    meta: MetaAction | None = None,
    unions: dict[str, tuple[str, ...]] | None = None,
) -> str:
    """One `(:action ...)` block; a meta-action gets a comment with its steps first."""
    lines = []
    if meta is not None:
        lines.append(f"  ; meta-action: {' -> '.join(s.action for s in meta.steps)}")
        if meta.description:
            lines.append(f"  ; {meta.description}")
    params = _params(action.parameters, unions or {})
    lines.append(f"  (:action {action.name}")
    lines.append(f"    :parameters ({params})")
    lines.append(f"    :precondition {_conj(action.preconditions, '    ')}")
    effects = [str(u) for u in action.universal_deletes]
    effects += [str(lit) for lit in action.effects]
    if action.cost is not None:
        effects.append(f"(increase (total-cost) {action.cost})")
    lines.append(f"    :effect {_conj_text(effects, '    ')})")
    return "\n".join(lines)


def _conj_text(parts: list[str], indent: str) -> str:
    if not parts:
        return "()"
    if len(parts) == 1:
        return parts[0]
    return "(and " + ("\n" + indent + "     ").join(parts) + ")"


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
    unions = dict(domain.unions)
    out.append("  (:predicates")
    for p in domain.predicates:
        inner = _params(p.params, unions)
        out.append(f"    ({p.name}{' ' + inner if inner else ''})")
    out[-1] += ")"
    if domain.functions:
        out.append("  (:functions")
        for f in domain.functions:
            inner = _params(f.params, unions)
            out.append(f"    ({f.name}{' ' + inner if inner else ''}) - number")
        out[-1] += ")"
    for a in domain.actions:
        out.append(render_action(a, unions=unions))
    if include_meta:
        for m in domain.meta_actions:
            out.append(render_action(m.action, m, unions))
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
    init = [str(a) for a in sorted(problem.init)]
    init += [f"(= {fn} {value})" for fn, value in problem.function_values]
    if problem.minimize_cost:
        init.append("(= (total-cost) 0)")
    out.append("  (:init\n" + "\n".join(f"    {a}" for a in init) + ")" if init else "  (:init)")
    out.append(f"  (:goal {_conj(problem.goal, '  ')})")
    if problem.minimize_cost:
        out.append("  (:metric minimize (total-cost))")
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
