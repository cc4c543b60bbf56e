"""Roles: the parts of learned actions that objects are given in order to generalize them.

Generalization (`relax_types`) lets an object play a part of a learned action that it was
not learned with (the duck in the cube's place: the object gets the parameter's type). A plan
with the relaxed knowledge uses some of these roles; when executing it shows that one does not
hold (the duck cannot be set down where the cube was), that role of that one action is taken
back and the relaxed knowledge plans again. The object keeps the type, so the other actions
of the same extension may still use it (lifting the lid off the duck, as off the cube)."""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass, replace

from domains_store.model import KnowledgeBase, Literal, Param, TypeDef
from scenarios.vocabulary import SceneVocabulary
from workers.explore.step import Step
from workers.world import Box


@dataclass(frozen=True, order=True)
class Role:
    """Object `obj` fills parameter `param` of learned action `action` without the kb it
    generalizes giving it that parameter's type."""

    action: str
    param: str
    obj: str

    def __str__(self) -> str:
        return f"{self.obj} as {self.param} of {self.action}"


def roles_used(
    kb: KnowledgeBase,
    relaxed: KnowledgeBase,
    steps: Sequence[Step],
    vocabulary: SceneVocabulary,
) -> list[Role]:
    """The roles `steps` (a plan with `relaxed`) give objects that `kb` does not: for every
    learned action in `steps`, each parameter not of `vocabulary`'s position type whose object
    has no type of `kb` at or below the parameter's type. In order of first use, without
    repeats. The parameter types are `kb`'s: `relaxed` may have narrowed them."""
    known = dict(kb.all_objects())
    out: list[Role] = []
    for step in steps:
        if relaxed.domain.meta_action(step.action) is None:
            continue
        own = kb.domain.meta_action(step.action)
        action = own.action if own is not None else relaxed.domain.action(step.action)
        h = (kb if own is not None else relaxed).domain.hierarchy
        binding = action.binding(step.args)
        for p in action.parameters:
            if vocabulary.is_position_type(relaxed.domain, p.type):
                continue
            obj = binding[p.name]
            if any(h.known(t) and h.is_subtype(t, p.type) for t in known.get(obj, ())):
                continue
            role = Role(step.action, p.name, obj)
            if role not in out:
                out.append(role)
    return out


def without_roles(
    kb: KnowledgeBase, relaxed: KnowledgeBase, roles: Iterable[Role]
) -> KnowledgeBase:
    """`relaxed` in which no object plays a role of `roles`: each such parameter of a learned
    action gets a new sub-type of its type that every object of that type has, except the
    objects whose role there was taken back. Other actions are unchanged, so an object may
    still play the same type's part in them. `kb` is the knowledge `relaxed` generalizes (its
    objects keep their roles whatever `roles` says)."""
    taken: dict[tuple[str, str], set[str]] = {}
    for r in sorted(set(roles)):
        taken.setdefault((r.action, r.param), set()).add(r.obj)
    if not taken:
        return relaxed
    domain = relaxed.domain
    h = domain.hierarchy
    objects = {o: list(types) for o, types in relaxed.objects}
    native = dict(kb.all_objects())
    for (action_name, param), banned in sorted(taken.items()):
        meta = domain.meta_action(action_name)
        if meta is None:
            continue
        action = meta.action
        p_type = next(p.type for p in action.parameters if p.name == param)
        sub = f"{p_type}-{action_name}-{param.lstrip('?')}"
        domain = domain.with_types([TypeDef(sub, p_type)])
        for o, types in objects.items():
            native_fit = any(h.known(t) and h.is_subtype(t, p_type) for t in native.get(o, ()))
            fits = any(h.known(t) and h.is_subtype(t, p_type) for t in types)
            if fits and (native_fit or o not in banned) and sub not in types:
                types.append(sub)
        params = tuple(Param(p.name, sub) if p.name == param else p for p in action.parameters)
        domain = domain.with_meta_action(replace(meta, action=replace(action, parameters=params)))
    return replace(relaxed, domain=domain, objects=tuple((o, tuple(t)) for o, t in objects.items()))


def roles_for_effect(
    relaxed: KnowledgeBase, step: Step, roles: Sequence[Role], effect: Literal
) -> list[Role]:
    """Of `roles` (of `step`), the ones the ground `effect` of `step` rests on: the roles of
    the parameters of the action's effects that ground to it (the table of "the lid is on the
    table", not the cube the lid uncovers). If no effect of the action grounds to it (it came
    from a step inside), the roles of the objects it names."""
    action = relaxed.domain.action(step.action)
    binding = action.binding(step.args)
    params = {
        a
        for lifted in action.effects
        if lifted.substitute(binding) == effect
        for a in lifted.atom.args
        if a.startswith("?")
    }
    if params:
        return [r for r in roles if r.param in params]
    return [r for r in roles if r.obj in effect.atom.args]


def similar_size(a: Box, b: Box, ratio: float) -> bool:
    """True if boxes `a` and `b` have extents within `ratio` of each other, largest with
    largest, smallest with smallest: the duck may stand in for the cube, not for the table it
    stands on or the container it goes into."""
    ea = sorted((hi - lo for lo, hi in zip(a[0], a[1], strict=True)), reverse=True)
    eb = sorted((hi - lo for lo, hi in zip(b[0], b[1], strict=True)), reverse=True)
    for x, y in zip(ea, eb, strict=True):
        small, large = min(x, y), max(x, y)
        if large > ratio * max(small, 1e-6):
            return False
    return True
