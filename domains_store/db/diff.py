"""Structured changes between two knowledge bases, their three-way re-application, and a
unified diff of the rendered PDDL.

The unit of change is an item: an action (basic or meta), a type, a predicate, an object (with
its types) or a position. `changes(old, new)` lists what was added, removed or changed per kind;
`rebase(base, theirs, ours)` re-applies the change `base -> ours` on top of `theirs`, which is
what the store does when two jobs finish from the same parent.
"""

from __future__ import annotations

import difflib
import json
from dataclasses import dataclass, replace
from typing import Any

from domains_store.model import (
    Action,
    HiddenValue,
    KnowledgeBase,
    MetaAction,
    MetaStep,
    Param,
    Position,
    Predicate,
    TypeDef,
)
from domains_store.pddl_render import render_knowledge
from domains_store.serialize import action_to_dict, meta_to_dict

KINDS = ("actions", "meta_actions", "types", "predicates", "objects", "positions", "goals")

Items = dict[str, Any]


def _items(kb: KnowledgeBase) -> dict[str, Items]:
    """Every kind of item by name, as JSON-comparable data."""
    d = kb.domain
    return {
        "actions": {a.name: _canon(action_to_dict(a)) for a in d.actions},
        "meta_actions": {m.name: _canon(meta_to_dict(m)) for m in d.meta_actions},
        "types": {t.name: t.parent for t in d.types},
        "predicates": {p.name: [[x.name, x.type] for x in p.params] for p in d.predicates},
        "objects": {o: sorted(ts) for o, ts in kb.objects},
        "positions": {p.name: list(p.xyz) for p in kb.positions},
        "goals": {str(g): g.how for g in kb.goals},
    }


def _canon(d: dict[str, Any]) -> dict[str, Any]:
    """Literal lists compared as sets (their order carries no meaning)."""
    out = dict(d)
    for key in ("preconditions", "effects", "unchecked_effects", "universal_deletes"):
        if key in out:
            out[key] = sorted(out[key], key=json.dumps)
    if "action" in out:
        out["action"] = _canon(out["action"])
    return out


def changes(old: KnowledgeBase | None, new: KnowledgeBase) -> dict[str, Any]:
    """`{kind: {"added": [...], "removed": [...], "changed": [...]}}` for every kind that
    differs, plus `"summary"`: one line per change in words. `old=None` lists all as added."""
    a = _items(old) if old is not None else {k: {} for k in KINDS}
    b = _items(new)
    out: dict[str, Any] = {}
    summary: list[str] = []
    for kind in KINDS:
        x, y = a[kind], b[kind]
        added = sorted(set(y) - set(x))
        removed = sorted(set(x) - set(y))
        changed = sorted(n for n in set(x) & set(y) if x[n] != y[n])
        if added or removed or changed:
            entry: dict[str, Any] = {"added": added, "removed": removed, "changed": []}
            word = kind.rstrip("s").replace("_", "-")
            summary += [f"added {word} {n}" for n in added]
            summary += [f"removed {word} {n}" for n in removed]
            for n in changed:
                item = {"name": n, "fields": _fields(x[n], y[n])}
                literals = _literal_changes(x[n], y[n]) if kind in _ACTION_KINDS else {}
                item.update(literals)
                entry["changed"].append(item)
                said = "; ".join(
                    f"{what.replace('_', ' ')[:-1]} {lit}"
                    for what, lits in literals.items()
                    for lit in lits
                )
                summary.append(f"changed {word} {n}" + (f": {said}" if said else ""))
            out[kind] = entry
    out["summary"] = summary
    return out


_ACTION_KINDS = ("actions", "meta_actions")


def _text(lit: list[Any]) -> str:
    """A stored literal `[positive, predicate, args...]` as PDDL."""
    positive, predicate, *args = lit
    atom = "(" + " ".join((str(predicate), *map(str, args))) + ")"
    return atom if positive else f"(not {atom})"


def _literal_changes(x: dict[str, Any], y: dict[str, Any]) -> dict[str, list[str]]:
    """What changed in an action's (or a meta-action's) literals: `added_preconditions`,
    `removed_preconditions`, `added_effects`, `removed_effects` as PDDL, those that are not
    empty (a refined action shows the precondition it got)."""
    a, b = x.get("action", x), y.get("action", y)
    out: dict[str, list[str]] = {}
    for key in ("preconditions", "effects"):
        old = {json.dumps(lit): lit for lit in a.get(key, [])}
        new = {json.dumps(lit): lit for lit in b.get(key, [])}
        added = [_text(new[k]) for k in sorted(set(new) - set(old))]
        removed = [_text(old[k]) for k in sorted(set(old) - set(new))]
        if added:
            out[f"added_{key}"] = added
        if removed:
            out[f"removed_{key}"] = removed
    return out


def _fields(x: Any, y: Any) -> list[str]:
    if isinstance(x, dict) and isinstance(y, dict):
        return sorted(k for k in set(x) | set(y) if x.get(k) != y.get(k))
    return ["value"]


def is_empty(ch: dict[str, Any]) -> bool:
    return not ch.get("summary")


def pddl_diff(old: KnowledgeBase, new: KnowledgeBase, a: str = "a", b: str = "b") -> str:
    """A unified diff of the rendered PDDL of two knowledge bases."""
    lines = difflib.unified_diff(
        render_knowledge(old).splitlines(keepends=True),
        render_knowledge(new).splitlines(keepends=True),
        fromfile=a,
        tofile=b,
    )
    return "".join(lines)


class RebaseConflict(ValueError):
    """The two changes cannot both be kept (they remove and change the same item)."""


def rebase(base: KnowledgeBase, theirs: KnowledgeBase, ours: KnowledgeBase) -> KnowledgeBase:
    """Apply the change `base -> ours` on top of `theirs`.

    Items ours added or changed are put into theirs; items ours removed are removed. When
    both sides added an item of the same name with different content, ours is renamed (an
    action `x` becomes `x-r2`, a type `t` becomes `t-r2`, with every reference in ours updated
    first), so neither extension is lost. Identical additions merge into one."""
    ours = _rename_clashes(base, theirs, ours)
    three = _Three(_items(base), _items(theirs), _items(ours))
    d_t, d_o = theirs.domain, ours.domain
    actions: list[Action] = three.pick(
        "actions", list(d_t.actions), list(d_o.actions), lambda a: a.name
    )
    metas: list[MetaAction] = three.pick(
        "meta_actions", list(d_t.meta_actions), list(d_o.meta_actions), lambda m: m.name
    )
    types: list[TypeDef] = three.pick("types", list(d_t.types), list(d_o.types), lambda t: t.name)
    preds: list[Predicate] = three.pick(
        "predicates", list(d_t.predicates), list(d_o.predicates), lambda p: p.name
    )
    objects = _merged_objects(base, theirs, ours)
    positions: list[Position] = three.pick(
        "positions", list(theirs.positions), list(ours.positions), lambda p: p.name
    )
    # Goal records are a set: both sides' records are kept (each side was verified on its own;
    # the caller re-checks the merge).
    goals = theirs
    for g in ours.goals:
        goals = goals.with_goal(g)
    domain = replace(
        d_t,
        actions=tuple(actions),
        meta_actions=tuple(metas),
        types=tuple(types),
        predicates=tuple(preds),
    )
    return replace(
        theirs,
        domain=domain,
        objects=tuple(objects),
        positions=tuple(positions),
        goals=goals.goals,
    )


@dataclass(frozen=True)
class _Three:
    """The named items (`_items`) of the base and of both sides of a rebase, ours renamed
    where it clashed (`_rename_clashes`)."""

    base: dict[str, Items]
    theirs: dict[str, Items]
    ours: dict[str, Items]

    def pick(
        self, kind: str, theirs_list: list[Any], ours_list: list[Any], name_of: Any
    ) -> list[Any]:
        """The items of `kind` after the rebase: theirs in their order, each replaced by ours
        where ours added or changed it and left out where ours removed it, then those only
        ours added. Raises RebaseConflict where one side changed what the other removed or
        changed."""
        b, t, o = self.base[kind], self.theirs[kind], self.ours[kind]
        by_name_ours = {name_of(x): x for x in ours_list}
        result = []
        for item in theirs_list:
            n = name_of(item)
            if n in b and n not in o:  # ours removed it
                if t.get(n) != b[n]:
                    raise RebaseConflict(
                        f"{kind} {n} was changed on one side, removed on the other"
                    )
                continue
            if n in o and o[n] != b.get(n) and o[n] != t[n]:  # ours added/changed it
                if n in b and t[n] != b[n]:
                    raise RebaseConflict(f"{kind} {n} was changed on both sides")
                result.append(by_name_ours[n])
            else:
                result.append(item)
        have = {name_of(x) for x in result} | {name_of(x) for x in theirs_list}
        for item in ours_list:
            n = name_of(item)
            if n not in have and n not in b:
                result.append(item)
        return result


def _merged_objects(
    base: KnowledgeBase, theirs: KnowledgeBase, ours: KnowledgeBase
) -> list[tuple[str, tuple[str, ...]]]:
    """The objects after the rebase: theirs in their order but those ours removed, each with
    its types merged as a set (theirs, less what ours dropped, plus what ours added), then the
    objects only ours added."""
    objects: list[tuple[str, tuple[str, ...]]] = []
    b_obj, t_obj, o_obj = dict(base.objects), dict(theirs.objects), dict(ours.objects)
    for name, ts in theirs.objects:
        if name in b_obj and name not in o_obj:
            continue
        if name in o_obj:
            # Types are a set: keep theirs, add what ours added, drop what ours dropped.
            added = [t for t in o_obj[name] if t not in b_obj.get(name, ())]
            dropped = {t for t in b_obj.get(name, ()) if t not in o_obj[name]}
            merged = [t for t in ts if t not in dropped] + [t for t in added if t not in ts]
            objects.append((name, tuple(merged)))
        else:
            objects.append((name, ts))
    for name, ts in ours.objects:
        if name not in t_obj and name not in b_obj:
            objects.append((name, ts))
    return objects


def _rename_clashes(
    base: KnowledgeBase, theirs: KnowledgeBase, ours: KnowledgeBase
) -> KnowledgeBase:
    """Rename in `ours` the actions, types and positions both sides added under one name with
    different content (a learned position never moves, so ours gets a new name)."""
    bi, ti, oi = _items(base), _items(theirs), _items(ours)
    taken_actions = set(ti["actions"]) | set(ti["meta_actions"]) | set(oi["actions"])
    taken_actions |= set(oi["meta_actions"])
    taken_types = set(ti["types"]) | set(oi["types"])
    action_map: dict[str, str] = {}
    type_map: dict[str, str] = {}
    for kind in ("actions", "meta_actions"):
        for n, v in oi[kind].items():
            if n not in bi[kind] and n in ti[kind] and ti[kind][n] != v:
                action_map[n] = _fresh(n, taken_actions)
    for n, parent in oi["types"].items():
        if n not in bi["types"] and n in ti["types"] and ti["types"][n] != parent:
            type_map[n] = _fresh(n, taken_types)
    taken_positions = set(ti["positions"]) | set(oi["positions"]) | set(ti["objects"])
    taken_positions |= set(oi["objects"])
    position_map: dict[str, str] = {}
    for n, xyz in oi["positions"].items():
        if n not in bi["positions"] and n in ti["positions"] and ti["positions"][n] != xyz:
            position_map[n] = _fresh(n, taken_positions)
    if not action_map and not type_map and not position_map:
        return ours
    return rename(ours, action_map, type_map, position_map)


def _fresh(name: str, taken: set[str]) -> str:
    k = 2
    while f"{name}-r{k}" in taken:
        k += 1
    new = f"{name}-r{k}"
    taken.add(new)
    return new


def rename(
    kb: KnowledgeBase,
    action_map: dict[str, str],
    type_map: dict[str, str],
    position_map: dict[str, str] | None = None,
) -> KnowledgeBase:
    """`kb` with actions, types and positions renamed, every reference included."""
    pmap = position_map or {}

    def ty(t: str) -> str:
        return type_map.get(t, t)

    def hidden(v: HiddenValue) -> HiddenValue:
        return pmap.get(v, v) if isinstance(v, str) else v

    def params(ps: tuple[Param, ...]) -> tuple[Param, ...]:
        return tuple(Param(p.name, ty(p.type)) for p in ps)

    def act(a: Action) -> Action:
        return replace(a, name=action_map.get(a.name, a.name), parameters=params(a.parameters))

    def meta(m: MetaAction) -> MetaAction:
        steps = tuple(
            MetaStep(
                action_map.get(s.action, s.action),
                s.bindings,
                tuple((k, hidden(v)) for k, v in s.hidden),
            )
            for s in m.steps
        )
        records = tuple(tuple((k, pmap.get(v, v)) for k, v in p) for p in m.parameterizations)
        return replace(m, action=act(m.action), steps=steps, parameterizations=records)

    d = kb.domain
    domain = replace(
        d,
        types=tuple(TypeDef(ty(t.name), ty(t.parent)) for t in d.types),
        predicates=tuple(Predicate(p.name, params(p.params)) for p in d.predicates),
        actions=tuple(act(a) for a in d.actions),
        meta_actions=tuple(meta(m) for m in d.meta_actions),
        constants=tuple((c, ty(t)) for c, t in d.constants),
    )
    objects = tuple((pmap.get(o, o), tuple(ty(t) for t in ts)) for o, ts in kb.objects)
    positions = tuple(replace(p, name=pmap.get(p.name, p.name)) for p in kb.positions)
    return replace(kb, domain=domain, objects=objects, positions=positions)
