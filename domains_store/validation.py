"""Goals and demonstrations checked against what the robot knows: predicates, objects with
their types, and skills. Every error names the culprit; nothing unchecked reaches PDDL. The one
check of the API, the workers, the CLI and the curricula."""

from __future__ import annotations

from collections.abc import Mapping, Sequence

from domains_store.model import KnowledgeBase, Literal, TypeHierarchy
from domains_store.names import is_name
from domains_store.pddl_parse import PDDLError, parse_literals

MAX_GOAL_LITERALS = 16


class Invalid(ValueError):
    """Bad input; the message says which part and why."""


def shown_types(types: Sequence[str], hierarchy: TypeHierarchy) -> str:
    """An object's types in the scene's words: the most general of them (the ones learning
    made for one object, subtypes of its scene type, are left out)."""
    general = [
        t
        for t in types
        if not any(o != t and hierarchy.known(t) and hierarchy.is_subtype(t, o) for o in types)
    ]
    return " or ".join(dict.fromkeys(general or list(types)))


def a(noun: str) -> str:
    """`noun` with its indefinite article."""
    return ("an " if noun[:1].lower() in "aeiou" else "a ") + noun


def parse_goal(text: str, kb: KnowledgeBase | None) -> tuple[Literal, ...]:
    """The goal's literals, checked against `kb` when there is one (syntax only otherwise)."""
    try:
        lits = parse_literals(text)
    except PDDLError as exc:
        raise Invalid(f"goal: {exc}") from None
    if not lits:
        raise Invalid("goal: empty; give at least one literal, e.g. (inside container1 cube1)")
    if len(lits) > MAX_GOAL_LITERALS:
        raise Invalid(f"goal: at most {MAX_GOAL_LITERALS} literals, got {len(lits)}")
    for lit in lits:
        if lit.atom.predicate == "=":
            raise Invalid(f"goal: {lit}: equality cannot be a goal")
    wanted = {lit.atom for lit in lits if lit.positive}
    for lit in lits:
        if not lit.positive and lit.atom in wanted:
            raise Invalid(f"goal: asks for {lit.atom} and its negation: no state reaches both")
    if kb is None:
        return tuple(lits)
    dom = kb.domain
    objects = dict(kb.all_objects())
    for lit in lits:
        atom = lit.atom
        if not dom.has_predicate(atom.predicate):
            known = ", ".join(p.name for p in dom.predicates)
            raise Invalid(f"goal: unknown predicate {atom.predicate!r} (known: {known})")
        pred = dom.predicate(atom.predicate)
        if len(atom.args) != pred.arity:
            raise Invalid(f"goal: {pred.name} takes {pred.arity} arguments, got {len(atom.args)}")
        for p, arg in zip(pred.params, atom.args, strict=True):
            _check_object(kb, objects, arg, p.type, "goal", f" in {lit}", pred.name, "there")
    return tuple(lits)


def _check_object(
    kb: KnowledgeBase,
    objects: Mapping[str, Sequence[str]],
    obj: str,
    type_: str,
    where: str,
    in_what: str,
    user: str,
    place: str,
) -> None:
    """Nothing if `obj` is an object of `kb` (its types in `objects`) that fits `type_`;
    otherwise Invalid at `where`: the object unknown (`in_what` after its name), or of types
    that do not fit what `user` needs at `place`."""
    types = objects.get(obj)
    if types is None:
        raise Invalid(f"{where}: unknown object {obj!r}{in_what}")
    if not kb.fits(obj, type_):
        raise Invalid(
            f"{where}: object {obj!r} is {a(shown_types(types, kb.domain.hierarchy))}, but "
            f"{user} needs {a(type_)} {place}"
        )


def check_demonstration(
    kb: KnowledgeBase | None,
    skills: Sequence[str],
    parameters: Sequence[Mapping[str, str]],
) -> None:
    """Skills must be actions of `kb`; each parameter a parameter of its skill (without '?')
    bound to an object of a fitting type. Parameters may be partial."""
    if len(parameters) not in (0, len(skills)):
        raise Invalid(
            f"parameters: one mapping per skill expected ({len(skills)}), got {len(parameters)}"
        )
    for i, skill in enumerate(skills):
        if not is_name(skill):
            raise Invalid(f"sequence[{i}]: invalid skill name {skill!r}")
        params = parameters[i] if parameters else {}
        for key, value in params.items():
            if not is_name(key) or not is_name(value):
                raise Invalid(f"parameters[{i}]: invalid name in {key!r}: {value!r}")
        if kb is None:
            continue
        dom = kb.domain
        if not dom.has_action(skill) or dom.meta_action(skill) is not None:
            known = ", ".join(a.name for a in dom.actions)
            raise Invalid(f"sequence[{i}]: unknown skill {skill!r} (known: {known})")
        action = dom.action(skill)
        by_name = {p.name[1:]: p for p in action.parameters}
        objects = dict(kb.all_objects())
        for key, value in params.items():
            p = by_name.get(key)
            if p is None:
                names = ", ".join(by_name) or "none"
                raise Invalid(
                    f"parameters[{i}]: skill {skill!r} has no parameter {key!r} (has: {names})"
                )
            if value in kb.position_index:
                continue
            _check_object(kb, objects, value, p.type, f"parameters[{i}]", "", skill, f"for {key!r}")
