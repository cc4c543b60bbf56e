"""The knowledge model: JSON round trip, content hash, symbolic world semantics."""

from __future__ import annotations

from dataclasses import replace

import pytest

from domains_store import (
    Action,
    Atom,
    Domain,
    InvalidName,
    KnowledgeBase,
    MetaAction,
    MetaStep,
    Param,
    Position,
    Predicate,
    Problem,
    TypeDef,
    content_hash,
    dumps,
    loads,
    neg,
    pos,
)
from workers.symbolic.world import SymbolicWorld


def sample_kb() -> KnowledgeBase:
    place = Action(
        "place",
        (Param("?obj", "item-graspable"), Param("?pos", "position"), Param("?rob", "robot")),
        (pos("in-hand", "?obj", "?rob"), pos("in-reach", "?pos", "?rob")),
        (pos("empty-hand", "?rob"), neg("in-hand", "?obj", "?rob")),
    )
    meta_action = Action(
        "place-inside-1",
        (
            Param("?cube1", "item-cube1-1"),
            Param("?container1", "item-container1-1"),
            Param("?pos", "position"),
            Param("?robot1", "robot"),
        ),
        (pos("in-hand", "?cube1", "?robot1"), neg("on", "?container1", "?cube1")),
        (pos("inside", "?container1", "?cube1"), pos("empty-hand", "?robot1")),
    )
    meta = MetaAction(
        meta_action,
        (
            MetaStep(
                "place",
                (("?obj", "?cube1"), ("?pos", "?pos"), ("?rob", "?robot1")),
                (("?extra", 0.25), ("?dir", (1.0, 0.0, 0.0))),
            ),
        ),
        parameterizations=((("?cube1", "cube1"), ("?pos", "position-1")),),
        description="learned for (inside container1 cube1)",
    )
    domain = Domain(
        "scene",
        types=(
            TypeDef("robot"),
            TypeDef("navgoal"),
            TypeDef("item", "navgoal"),
            TypeDef("position", "navgoal"),
            TypeDef("item-graspable", "item"),
            TypeDef("item-cube1-1", "item-graspable"),
            TypeDef("item-container1-1", "item"),
        ),
        predicates=(
            Predicate("in-hand", (Param("?obj", "item"), Param("?rob", "robot"))),
            Predicate("in-reach", (Param("?t", "navgoal"), Param("?rob", "robot"))),
            Predicate("empty-hand", (Param("?rob", "robot"),)),
            Predicate("on", (Param("?a", "item"), Param("?b", "item"))),
            Predicate("inside", (Param("?a", "item"), Param("?b", "item"))),
        ),
        actions=(place,),
        meta_actions=(meta,),
        constants=(("robot1", "robot"),),
    )
    return KnowledgeBase(
        domain,
        objects=(
            ("cube1", ("item-graspable", "item-cube1-1")),
            ("container1", ("item", "item-container1-1")),
            ("position-1", ("position",)),
        ),
        positions=(Position("position-1", (3.5, -0.25, 0.75)),),
        scene="rearrangement",
    )


def test_json_round_trip_is_lossless() -> None:
    kb = sample_kb()
    again = loads(dumps(kb))
    assert again == kb
    assert dumps(again) == dumps(kb)
    assert content_hash(again) == content_hash(kb)


def test_hash_ignores_order_but_not_content() -> None:
    kb = sample_kb()
    shuffled = replace(
        kb,
        objects=tuple(reversed(kb.objects)),
        domain=replace(
            kb.domain,
            types=tuple(reversed(kb.domain.types)),
            predicates=tuple(reversed(kb.domain.predicates)),
        ),
    )
    assert content_hash(shuffled) == content_hash(kb)
    changed = kb.with_object_types("cube1", ["item-container1-1"])
    assert content_hash(changed) != content_hash(kb)
    assert content_hash(kb) == content_hash(sample_kb())  # stable across constructions


def test_objects_of_type_follows_hierarchy_and_multi_types() -> None:
    kb = sample_kb()
    assert kb.objects_of_type("item") == ("container1", "cube1")
    assert kb.objects_of_type("item-cube1-1") == ("cube1",)
    assert kb.objects_of_type("robot") == ("robot1",)


def test_an_object_fits_a_type_it_has_or_descends_from() -> None:
    kb = sample_kb()
    assert kb.fits("cube1", "item") and kb.fits("cube1", "item-cube1-1")
    assert not kb.fits("container1", "item-cube1-1")
    assert kb.fits("robot1", "robot"), "a domain constant, with its declared type"
    assert not kb.fits("nothing", "item") and not kb.fits("cube1", "no-such-type")


def test_invalid_names_never_enter_the_model() -> None:
    for bad in ("Cube", "1x", "a b", "x)", "(", "", "a;b"):
        with pytest.raises(InvalidName):
            Atom("on", (bad,))


def test_meta_step_bindings_override_hidden() -> None:
    kb = sample_kb()
    step = kb.domain.meta_actions[0].steps[0]
    args = step.arguments(
        kb.domain.action("place"),
        {"?cube1": "cube1", "?pos": "position-1", "?robot1": "robot1", "?container1": "c"},
    )
    assert args == {"?obj": "cube1", "?pos": "position-1", "?rob": "robot1"}


def test_symbolic_world_semantics() -> None:
    toggle = Action(
        "toggle",
        (Param("?x"),),
        (pos("p", "?x"),),
        (neg("p", "?x"), pos("p", "?x"), pos("q", "?x")),
    )
    dom = Domain(
        "w",
        predicates=(Predicate("p", (Param("?x"),)), Predicate("q", (Param("?x"),))),
        actions=(toggle,),
    )
    prob = Problem(
        "pr", "w", (("a", ("object",)), ("b", ("object",))), frozenset({Atom("p", ("a",))}), ()
    )
    world = SymbolicWorld(dom, prob)
    sid = world.save()
    res = world.execute("toggle", ("b",))
    assert not res.success and res.failed == pos("p", "b")
    assert world.state() == frozenset({Atom("p", ("a",))})
    assert world.execute("toggle", ("a",)).success
    # Deletes are applied before adds: p(a) is both deleted and added, so it stays true.
    assert world.holds(Atom("p", ("a",))) and world.holds(Atom("q", ("a",)))
    world.restore(sid)
    assert not world.holds(Atom("q", ("a",)))
    assert not world.execute("nope", ()).success
    assert "unknown object" in world.execute("toggle", ("zz",)).reason


def test_a_wrong_type_is_named_in_the_scenes_words() -> None:
    from domains_store.model import TypeHierarchy
    from domains_store.validation import a, shown_types

    h = TypeHierarchy((("item", "object"), ("item-cube1-1", "item"), ("robot", "object")))
    # the type learning made for one object is not shown, its scene type is
    assert shown_types(("item", "item-cube1-1"), h) == "item"
    assert shown_types(("robot",), h) == "robot"
    assert a("item") == "an item" and a("robot") == "a robot"


def test_a_goal_and_its_negation_is_refused() -> None:
    import pytest

    from domains_store.validation import Invalid, parse_goal

    with pytest.raises(Invalid, match="and its negation"):
        parse_goal("(inside container1 cube1) (not (inside container1 cube1))", None)
    assert len(parse_goal("(inside container1 cube1) (not (inside container2 cube1))", None)) == 2
