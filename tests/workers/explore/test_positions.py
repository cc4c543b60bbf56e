"""The pool of sampled positions: names, anchors, forgetting, adding to a knowledge base."""

from __future__ import annotations

from domains_store.model import Domain, KnowledgeBase, TypeDef
from workers.explore.positions import Anchor, PositionPool


def test_positions_are_numbered_in_the_order_made_and_a_forgotten_number_is_not_reused() -> None:
    pool = PositionPool("position")
    a = pool.new((0.0, 0.0, 1.0), Anchor("table", (0.5, 0.5, 0.5), 0.1))
    b = pool.new((1.0, 0.0, 1.0))
    assert (a.name, b.name) == ("sample-1", "sample-2")
    assert pool.anchor(a.name) == Anchor("table", (0.5, 0.5, 0.5), 0.1)
    assert pool.anchor(b.name) is None, "a moved learned position has no anchor"
    pool.forget(a.name)
    assert a.name not in pool and pool.get(a.name) is None and pool.anchor(a.name) is None
    assert pool.new((2.0, 0.0, 1.0)).name == "sample-3"


def test_add_to_gives_the_knowledge_only_the_pools_positions_it_lacks() -> None:
    domain = Domain("d", types=(TypeDef("place"), TypeDef("item")))
    kb = KnowledgeBase(domain, (("cube", ("item",)),))
    pool = PositionPool("place")
    p = pool.new((0.0, 1.0, 0.5))
    out = pool.add_to(kb, [p.name, "cube", "unknown", p.name])
    assert out.position_index[p.name] == p
    assert out.object_types[p.name] == ("place",), "the scene's position type"
    assert pool.add_to(out, [p.name]) == out
    assert pool.add_to(kb, []) == kb
