"""JSON form of the knowledge model, and its content hash.

`kb_to_dict` keeps the order of everything, so a round trip is lossless. `content_hash`
hashes a canonical form in which every set-like collection (types, predicates, actions,
literals, objects, an object's types, positions) is sorted, so the same knowledge gives the
same hash whatever order it was built in.
"""

from __future__ import annotations

import hashlib
import json
from typing import Any

from domains_store.model import (
    Action,
    Atom,
    Cost,
    Domain,
    GoalRecord,
    HiddenValue,
    KnowledgeBase,
    Literal,
    MetaAction,
    MetaStep,
    Param,
    Position,
    Predicate,
    TypeDef,
    UniversalDelete,
)

FORMAT_VERSION = 1

JSON = dict[str, Any]


def _lit(lit: Literal) -> list[Any]:
    return [lit.positive, lit.atom.predicate, *lit.atom.args]


def _unlit(data: list[Any]) -> Literal:
    positive, predicate, *args = data
    if not isinstance(positive, bool):
        raise ValueError(f"literal {data!r}: first element must be true or false")
    return Literal(Atom(str(predicate), tuple(str(a) for a in args)), positive)


def _params(params: tuple[Param, ...]) -> list[list[str]]:
    return [[p.name, p.type] for p in params]


def _unparams(data: list[Any]) -> tuple[Param, ...]:
    return tuple(Param(str(n), str(t)) for n, t in data)


def action_to_dict(a: Action) -> JSON:
    d: JSON = {
        "name": a.name,
        "parameters": _params(a.parameters),
        "preconditions": [_lit(x) for x in a.preconditions],
        "effects": [_lit(x) for x in a.effects],
    }
    if a.unchecked_effects:
        d["unchecked_effects"] = [_lit(x) for x in a.unchecked_effects]
    if a.cost is not None:  # only when present, so cost-free domains keep their hashes
        d["cost"] = [a.cost.constant, a.cost.function, *a.cost.args]
    if a.universal_deletes:  # likewise
        d["universal_deletes"] = [
            {"variables": _params(u.variables), "atom": [u.atom.predicate, *u.atom.args]}
            for u in a.universal_deletes
        ]
    return d


def _ununiversal(data: JSON) -> UniversalDelete:
    predicate, *args = data["atom"]
    return UniversalDelete(
        _unparams(data["variables"]), Atom(str(predicate), tuple(str(a) for a in args))
    )


def _uncost(data: list[Any] | None) -> Cost | None:
    if data is None:
        return None
    constant, function, *args = data
    return Cost(int(constant), str(function), tuple(str(a) for a in args))


def action_from_dict(d: JSON) -> Action:
    return Action(
        name=d["name"],
        parameters=_unparams(d.get("parameters", [])),
        preconditions=tuple(_unlit(x) for x in d.get("preconditions", [])),
        effects=tuple(_unlit(x) for x in d.get("effects", [])),
        unchecked_effects=tuple(_unlit(x) for x in d.get("unchecked_effects", [])),
        cost=_uncost(d.get("cost")),
        universal_deletes=tuple(_ununiversal(u) for u in d.get("universal_deletes", [])),
    )


def _hidden_to_json(v: HiddenValue) -> Any:
    return list(v) if isinstance(v, tuple) else v


def _hidden_from_json(v: Any) -> HiddenValue:
    if isinstance(v, list):
        return tuple(float(x) for x in v)
    if isinstance(v, bool):
        raise ValueError("hidden values cannot be booleans")
    if isinstance(v, int | float):
        return float(v)
    return str(v)


def meta_to_dict(m: MetaAction) -> JSON:
    return {
        "action": action_to_dict(m.action),
        "steps": [
            {
                "action": s.action,
                "bindings": [list(b) for b in s.bindings],
                "hidden": [[k, _hidden_to_json(v)] for k, v in s.hidden],
            }
            for s in m.steps
        ],
        "parameterizations": [[list(kv) for kv in p] for p in m.parameterizations],
        "description": m.description,
    }


def meta_from_dict(d: JSON) -> MetaAction:
    steps = tuple(
        MetaStep(
            action=s["action"],
            bindings=tuple((str(a), str(b)) for a, b in s.get("bindings", [])),
            hidden=tuple((str(k), _hidden_from_json(v)) for k, v in s.get("hidden", [])),
        )
        for s in d["steps"]
    )
    return MetaAction(
        action=action_from_dict(d["action"]),
        steps=steps,
        parameterizations=tuple(
            tuple((str(k), str(v)) for k, v in p) for p in d.get("parameterizations", [])
        ),
        description=str(d.get("description", "")),
    )


def domain_to_dict(dom: Domain) -> JSON:
    fs = dom.functions
    return {
        "name": dom.name,
        "requirements": list(dom.requirements),
        "types": [[t.name, t.parent] for t in dom.types],
        "constants": [list(c) for c in dom.constants],
        "predicates": [{"name": p.name, "parameters": _params(p.params)} for p in dom.predicates],
        "actions": [action_to_dict(a) for a in dom.actions],
        "meta_actions": [meta_to_dict(m) for m in dom.meta_actions],
        # Only when present, so domains without them keep their content hashes.
        **(
            {"functions": [{"name": f.name, "parameters": _params(f.params)} for f in fs]}
            if dom.functions
            else {}
        ),
        **({"unions": [[u, list(ms)] for u, ms in dom.unions]} if dom.unions else {}),
    }


def domain_from_dict(d: JSON) -> Domain:
    return Domain(
        name=d["name"],
        requirements=tuple(d.get("requirements", [])),
        types=tuple(TypeDef(n, p) for n, p in d.get("types", [])),
        constants=tuple((str(c), str(t)) for c, t in d.get("constants", [])),
        predicates=tuple(
            Predicate(p["name"], _unparams(p.get("parameters", [])))
            for p in d.get("predicates", [])
        ),
        actions=tuple(action_from_dict(a) for a in d.get("actions", [])),
        meta_actions=tuple(meta_from_dict(m) for m in d.get("meta_actions", [])),
        functions=tuple(
            Predicate(f["name"], _unparams(f.get("parameters", []))) for f in d.get("functions", [])
        ),
        unions=tuple((str(u), tuple(str(m) for m in ms)) for u, ms in d.get("unions", [])),
    )


def goal_to_dict(g: GoalRecord) -> JSON:
    out: JSON = {"goal": [_lit(x) for x in g.goal], "variant": g.variant, "how": g.how}
    if g.verified:  # left out when empty: records stored before it keep their hash
        out["verified"] = g.verified
    return out


def goal_from_dict(d: JSON) -> GoalRecord:
    return GoalRecord(
        goal=tuple(_unlit(x) for x in d["goal"]),
        variant=str(d.get("variant") or ""),
        how=str(d.get("how", "learned")),
        verified=str(d.get("verified") or ""),
    )


def kb_to_dict(kb: KnowledgeBase) -> JSON:
    """The knowledge base as plain JSON data (order preserved). `goals` is left out when
    there are none, so knowledge stored before goal records existed keeps its hash."""
    d: JSON = {
        "format": FORMAT_VERSION,
        "scene": kb.scene,
        "domain": domain_to_dict(kb.domain),
        "objects": [[o, list(ts)] for o, ts in kb.objects],
        "positions": [[p.name, list(p.xyz)] for p in kb.positions],
    }
    if kb.goals:
        d["goals"] = [goal_to_dict(g) for g in kb.goals]
    return d


def kb_from_dict(d: JSON) -> KnowledgeBase:
    """Inverse of `kb_to_dict`; raises ValueError (or KeyError) on malformed data."""
    if d.get("format") != FORMAT_VERSION:
        raise ValueError(f"unsupported knowledge base format {d.get('format')!r}")
    positions = []
    for name, xyz in d.get("positions", []):
        x, y, z = (float(v) for v in xyz)
        positions.append(Position(str(name), (x, y, z)))
    return KnowledgeBase(
        domain=domain_from_dict(d["domain"]),
        objects=tuple((str(o), tuple(str(t) for t in ts)) for o, ts in d.get("objects", [])),
        positions=tuple(positions),
        scene=str(d.get("scene", "")),
        goals=tuple(goal_from_dict(g) for g in d.get("goals", [])),
    )


def dumps(kb: KnowledgeBase, indent: int | None = 2) -> str:
    """The knowledge base as JSON text."""
    return json.dumps(kb_to_dict(kb), indent=indent, sort_keys=False)


def loads(text: str) -> KnowledgeBase:
    """Parse JSON text written by `dumps`."""
    return kb_from_dict(json.loads(text))


def _canonical(d: JSON) -> JSON:
    dom = d["domain"]

    def canon_action(a: JSON) -> JSON:
        return {
            **a,
            "preconditions": sorted(a["preconditions"], key=json.dumps),
            "effects": sorted(a["effects"], key=json.dumps),
            "unchecked_effects": sorted(a.get("unchecked_effects", []), key=json.dumps),
            **(
                {"universal_deletes": sorted(a["universal_deletes"], key=json.dumps)}
                if a.get("universal_deletes")
                else {}
            ),
        }

    metas = []
    for m in dom["meta_actions"]:
        metas.append(
            {
                **m,
                "action": canon_action(m["action"]),
                "parameterizations": sorted(
                    (sorted(p) for p in m["parameterizations"]), key=json.dumps
                ),
            }
        )
    out = {
        "format": d["format"],
        "scene": d["scene"],
        "domain": {
            "name": dom["name"],
            "requirements": sorted(dom["requirements"]),
            "types": sorted(dom["types"]),
            "constants": sorted(dom["constants"]),
            "predicates": sorted(dom["predicates"], key=lambda p: p["name"]),
            "actions": sorted((canon_action(a) for a in dom["actions"]), key=lambda a: a["name"]),
            "meta_actions": sorted(metas, key=lambda m: m["action"]["name"]),
            **(
                {"functions": sorted(dom["functions"], key=lambda f: f["name"])}
                if dom.get("functions")
                else {}
            ),
            **({"unions": sorted(dom["unions"])} if dom.get("unions") else {}),
        },
        "objects": sorted([o, sorted(ts)] for o, ts in d["objects"]),
        "positions": sorted(d["positions"]),
    }
    if d.get("goals"):
        out["goals"] = sorted(d["goals"], key=json.dumps)
    return out


def content_hash(kb: KnowledgeBase) -> str:
    """SHA-256 of the canonical JSON: equal knowledge, equal hash."""
    canon = _canonical(kb_to_dict(kb))
    text = json.dumps(canon, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()


def domain_hash(domain: Domain) -> str:
    """SHA-256 of the canonical JSON of a domain alone (the planner cache key)."""
    return content_hash(KnowledgeBase(domain=domain))
