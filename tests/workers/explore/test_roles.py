"""Roles taken back during generalization: per action, never from the object's native ones."""

from __future__ import annotations

from pathlib import Path

from domains_store.model import Atom, Literal
from domains_store.pddl_parse import parse_domain
from domains_store.pddl_render import render_domain
from domains_store.serialize import loads
from scenarios.vocabulary import DEFAULT_VOCABULARY
from workers.explore.context import Step
from workers.explore.generalization import relax_types
from workers.explore.roles import (
    Role,
    roles_for_effect,
    roles_used,
    similar_size,
    without_roles,
)

PRIOR_C1 = Path(__file__).resolve().parents[2] / "data" / "kb_after_c1.json"
PLACE_INSIDE = ("pos-1-2", "robot1", "{obj}", "grasp0", "container1", "lid1", "table")
PLACE_ON = ("pos-1-1", "robot1", "{obj}", "grasp0", "container1", "table")


def _step(action: str, args: tuple[str, ...], obj: str) -> Step:
    return Step(action, tuple(a.format(obj=obj) for a in args))


def test_roles_used_are_the_parts_the_kb_does_not_give() -> None:
    kb = loads(PRIOR_C1.read_text())
    relaxed = relax_types(kb, ("duck",), (), vocabulary=DEFAULT_VOCABULARY)
    assert roles_used(
        kb, relaxed, [_step("place-inside-1", PLACE_INSIDE, "duck")], vocabulary=DEFAULT_VOCABULARY
    ) == [Role("place-inside-1", "?cube1", "duck")]
    # the object it was learned with plays no new role; basic actions give none
    assert (
        roles_used(
            kb,
            relaxed,
            [_step("place-inside-1", PLACE_INSIDE, "cube1")],
            vocabulary=DEFAULT_VOCABULARY,
        )
        == []
    )
    assert (
        roles_used(
            kb,
            relaxed,
            [Step("grasp", ("duck", "grasp0", "robot1"))],
            vocabulary=DEFAULT_VOCABULARY,
        )
        == []
    )


def test_a_role_taken_back_from_one_action_stays_for_the_others() -> None:
    kb = loads(PRIOR_C1.read_text())
    relaxed = relax_types(kb, ("duck",), (), vocabulary=DEFAULT_VOCABULARY)
    narrowed = without_roles(kb, relaxed, [Role("place-inside-1", "?cube1", "duck")])
    params = {p.name: p.type for p in narrowed.domain.action("place-inside-1").parameters}
    types = dict(narrowed.all_objects())
    # the learned object keeps the part, the duck lost it, in that action only
    assert params["?cube1"] in types["cube1"]
    assert params["?cube1"] not in types["duck"]
    assert narrowed.domain.hierarchy.is_subtype(params["?cube1"], "item-cube1-1")
    assert "item-cube1-1" in types["duck"]
    assert roles_used(
        kb, narrowed, [_step("place-on-1", PLACE_ON, "duck")], vocabulary=DEFAULT_VOCABULARY
    ) == [Role("place-on-1", "?lid1", "duck")]
    # the narrowed domain is still a domain the planner reads
    assert parse_domain(render_domain(narrowed.domain)).name == narrowed.domain.name
    # nothing to take back: the same knowledge
    assert without_roles(kb, relaxed, []) is relaxed


def test_the_roles_an_effect_rests_on_are_its_parameters() -> None:
    kb = loads(PRIOR_C1.read_text())
    relaxed = relax_types(kb, ("duck", "container2"), (), vocabulary=DEFAULT_VOCABULARY)
    # lid1's part played by the duck, container1's by container2, on the real table
    step = Step("place-on-1", ("pos-1-1", "robot1", "duck", "grasp0", "container2", "table"))
    roles = roles_used(kb, relaxed, [step], vocabulary=DEFAULT_VOCABULARY)
    assert set(roles) == {
        Role("place-on-1", "?lid1", "duck"),
        Role("place-on-1", "?container1", "container2"),
    }
    landed = Literal(Atom("on", ("table", "duck")), True)
    assert roles_for_effect(relaxed, step, roles, landed) == [Role("place-on-1", "?lid1", "duck")]
    lifted_off = Literal(Atom("on", ("container2", "duck")), False)
    assert set(roles_for_effect(relaxed, step, roles, lifted_off)) == set(roles)
    # an effect of no lifted effect (from a step inside): the roles of the objects it names
    other = Literal(Atom("clear", ("container2",)), True)
    assert roles_for_effect(relaxed, step, roles, other) == [
        Role("place-on-1", "?container1", "container2")
    ]


def test_roles_are_counted_against_the_kb_after_narrowing() -> None:
    kb = loads(PRIOR_C1.read_text())
    relaxed = relax_types(kb, ("duck",), (), vocabulary=DEFAULT_VOCABULARY)
    narrowed = without_roles(kb, relaxed, [Role("place-inside-1", "?cube1", "duck")])
    # the learned objects play their own parts in the narrowed action: no role
    assert (
        roles_used(
            kb,
            narrowed,
            [_step("place-inside-1", PLACE_INSIDE, "cube1")],
            vocabulary=DEFAULT_VOCABULARY,
        )
        == []
    )


def test_a_part_is_played_by_an_object_of_a_like_size() -> None:
    cube = ((0.0, 0.0, 0.0), (0.064, 0.064, 0.05))
    duck = ((1.0, 1.0, 0.0), (1.055, 1.074, 0.07))  # turned: extents compare sorted
    table = ((0.0, 0.0, 0.0), (1.5, 1.0, 0.63))
    container = ((0.0, 0.0, 0.6), (0.302, 0.202, 0.702))
    assert similar_size(cube, duck, 3.0) and similar_size(duck, cube, 3.0)
    assert not similar_size(container, table, 3.0)
    assert not similar_size(duck, container, 3.0)
    assert similar_size(duck, container, 10.0)
