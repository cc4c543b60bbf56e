"""Lifting a sequence into a meta-action: consistent bindings, regression, net effects, checks.

The sequences are the robot's own (rearrangement scene domain, no simulator): a lid put aside
and a cube put into a container, with a navigation that sets off from a place the robot was
only *observed* at (within a metre of the table), as closed-loop completion produces them.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from domains_store import parse_domain
from domains_store.model import Atom, KnowledgeBase, Literal, Position, neg, pos
from scenarios.vocabulary import DEFAULT_VOCABULARY
from workers.explore.extension import ExtensionRejected, create_meta_action
from workers.explore.lifting import (
    Contradiction,
    check_action,
    consistent_steps,
    net_effects,
    regress,
    source_parameters,
    touches,
    universal_effects,
)
from workers.explore.step import Step

DOMAIN = Path(__file__).resolve().parents[3] / "scenarios/scenes/rearrangement/domain.pddl"


@pytest.fixture(scope="module")
def kb() -> KnowledgeBase:
    domain = parse_domain(DOMAIN.read_text())
    objects = (
        ("table", ("item",)),
        ("container1", ("item",)),
        ("lid1", ("item-loose",)),
        ("cube1", ("item-loose",)),
        ("pos-1-1", ("position",)),
        ("pos-1-2", ("position",)),
    )
    kb = KnowledgeBase(domain, objects, scene="rearrangement")
    kb = kb.with_position(Position("pos-1-1", (3.0, -0.2, 0.7)))
    return kb.with_position(Position("pos-1-2", (3.5, -0.25, 0.68)))


def _start() -> frozenset[Atom]:
    """The model's state after the fill: lid1 in the hand, the robot at pos-1-1 (where the
    world observes it `at` the table as well: it is within a metre of it)."""
    atoms = [
        pos("at", "pos-1-1", "robot1"),
        pos("in-reach", "pos-1-1", "robot1"),
        pos("in-hand", "lid1", "robot1"),
        pos("grasped-with", "lid1", "grasp0", "robot1"),
        pos("on", "container1", "lid1"),
        pos("on", "table", "cube1"),
    ]
    atoms += [pos("has-grasp", o, "grasp0") for o in ("lid1", "cube1", "pos-1-1", "pos-1-2")]
    atoms += [pos("clear", o) for o in ("lid1", "cube1", "pos-1-1", "pos-1-2")]
    return frozenset(lit.atom for lit in atoms)


def _sequence() -> list[Step]:
    return [
        Step("place", ("lid1", "pos-1-1", "grasp0", "robot1")),
        # planned from the observed state: it sets off from the table
        Step("nav-in-reach", ("table", "cube1", "grasp0", "robot1")),
        Step("grasp", ("cube1", "grasp0", "robot1")),
        Step("nav-in-reach", ("cube1", "pos-1-2", "grasp0", "robot1")),
        Step("place", ("cube1", "pos-1-2", "grasp0", "robot1")),
    ]


def test_source_parameters_are_where_an_action_starts_from(kb: KnowledgeBase) -> None:
    assert source_parameters(kb.domain.action("nav-in-reach")) == {"?current_pos", "?gid"}
    assert "?obj" not in source_parameters(kb.domain.action("grasp"))


def test_a_navigation_sets_off_from_where_the_model_says_the_robot_is(kb: KnowledgeBase) -> None:
    steps, states = consistent_steps(kb, _sequence(), _start())
    assert steps[1].args[0] == "pos-1-1", "rebound from the observed table to the model's place"
    assert steps[3].args[0] == "cube1"
    assert len(states) == len(steps) + 1
    # unchanged steps stay the same objects
    assert steps[0] == _sequence()[0] and steps[2] == _sequence()[2]


def test_regression_keeps_one_robot_place_and_nothing_an_earlier_step_set(
    kb: KnowledgeBase,
) -> None:
    raw = regress(kb, _sequence())
    assert pos("at", "table", "robot1") in raw, "as planned from the observed state"
    steps, _ = consistent_steps(kb, _sequence(), _start())
    pre = regress(kb, steps)
    places = [lit for lit in pre if lit.atom.predicate == "at"]
    assert places == [pos("at", "pos-1-1", "robot1")]
    # produced inside the sequence, so never a precondition
    assert pos("in-reach", "cube1", "robot1") not in pre
    assert pos("in-hand", "cube1", "robot1") not in pre
    assert pos("in-hand", "lid1", "robot1") in pre


def test_net_effects_leave_out_intermediate_atoms_and_what_the_navigation_forgets(
    kb: KnowledgeBase,
) -> None:
    steps, _ = consistent_steps(kb, _sequence(), _start())
    pre = regress(kb, steps)
    universal = universal_effects(kb, steps)
    assert {str(u) for u in universal} == {
        "(forall (?any - navgoal) (not (in-reach ?any robot1)))",
        "(forall (?any - navgoal) (not (at ?any robot1)))",
    }
    effects, unchecked = net_effects(touches(kb, steps), pre, universal)
    atoms = {lit.atom for lit in effects}
    # in reach of where it went last, and of nothing else (the universal delete says that)
    assert [a for a in atoms if a.predicate == "in-reach"] == [
        Atom("in-reach", ("pos-1-2", "robot1"))
    ]
    assert Atom("at", ("cube1", "robot1")) not in atoms, "the robot passed by the cube"
    assert pos("at", "pos-1-2", "robot1") in effects
    assert neg("at", "pos-1-1", "robot1") not in effects, "forgotten by the universal delete"
    assert Atom("in-hand", ("cube1", "robot1")) not in atoms, "grasped and put down again"
    assert pos("empty-hand", "robot1") in effects, "the hand held the lid before"
    assert set(unchecked) <= set(effects)


def test_a_step_needing_what_an_earlier_one_undid_is_a_contradiction(kb: KnowledgeBase) -> None:
    steps = [
        Step("place", ("lid1", "pos-1-1", "grasp0", "robot1")),
        Step("place", ("lid1", "pos-1-2", "grasp0", "robot1")),  # lid1 is no longer held
    ]
    with pytest.raises(Contradiction):
        regress(kb, steps)


def test_the_meta_action_is_small_and_applicable_where_it_was_learned(kb: KnowledgeBase) -> None:
    steps, states = consistent_steps(kb, _sequence(), _start())
    goal = [pos("inside", "container1", "cube1")]
    new_kb, name = create_meta_action(
        kb, steps, goal, [], 1, states[0], volatile=("in-reach",), vocabulary=DEFAULT_VOCABULARY
    )
    meta = new_kb.domain.meta_action(name)
    assert meta is not None and name == "place-inside-1"
    params = {p.name for p in meta.action.parameters}
    # one parameter per object used; the robot and the grasp id stay constants
    assert params == {"?lid1", "?pos-1-1", "?cube1", "?pos-1-2", "?container1"}
    # it ends in reach of the last position only, and one place: the universal deletes
    reach = [lit for lit in meta.action.effects if lit.atom.predicate == "in-reach"]
    assert reach == [pos("in-reach", "?pos-1-2", "robot1")]
    assert {u.atom.predicate for u in meta.action.universal_deletes} == {"in-reach", "at"}
    assert pos("inside", "?container1", "?cube1") in meta.action.effects
    # the objects got the new roles' sub-types
    assert "item-loose-cube1-1" in new_kb.object_types["cube1"]
    assert meta.parameterizations, "learned positions are tied to the objects they worked with"


def test_an_action_that_could_never_apply_is_rejected(kb: KnowledgeBase) -> None:
    # lifted as planned from observations, the sequence needs the robot at the table, where
    # the model never has it when the action starts
    goal = [pos("inside", "container1", "cube1")]
    with pytest.raises(ExtensionRejected, match="does not hold where it was learned"):
        create_meta_action(
            kb,
            _sequence(),
            goal,
            [],
            1,
            _start(),
            volatile=("in-reach",),
            vocabulary=DEFAULT_VOCABULARY,
        )


def test_check_action_names_contradictions_and_false_static_facts(kb: KnowledgeBase) -> None:
    from domains_store.model import Action, Param

    bad = Action(
        "bad",
        (Param("?x", "item"),),
        (pos("in-hand", "?x", "robot1"), Literal(Atom("in-hand", ("?x", "robot1")), False)),
        (pos("open", "?x"),),
    )
    why = check_action(kb, bad, ["cube1"], _start())
    assert why is not None and "negation" in why
    static = Action("static", (Param("?x", "item"),), (pos("has-grasp", "?x", "grasp1"),), ())
    why = check_action(kb, static, ["cube1"], _start())
    assert why is not None and "static precondition" in why


def test_a_navigation_to_where_the_robot_is_leaves_it_in_reach(kb: KnowledgeBase) -> None:
    """A step that deletes and adds one atom leaves it true (PDDL applies deletes first): a
    rebound navigation from a place to itself does not undo the `in-reach` the next step needs."""
    steps = [
        Step("nav-in-reach", ("pos-1-1", "pos-1-1", "grasp0", "robot1")),
        Step("place", ("lid1", "pos-1-1", "grasp0", "robot1")),
    ]
    pre = regress(kb, steps)
    assert pos("in-reach", "pos-1-1", "robot1") not in pre
    assert pos("at", "pos-1-1", "robot1") in pre


def test_a_volatile_need_an_earlier_navigation_undid_is_no_contradiction(
    kb: KnowledgeBase,
) -> None:
    """The robot walked on to put the lid down and still reached the cube: the model deletes
    `in-reach` of where a navigation sets off from, the world did not. The step ran, so for a
    volatile predicate that is no contradiction and no precondition either."""
    steps = [
        Step("nav-in-reach", ("pos-1-1", "cube1", "grasp0", "robot1")),
        Step("nav-in-reach", ("cube1", "pos-1-2", "grasp0", "robot1")),
        Step("place", ("lid1", "pos-1-2", "grasp0", "robot1")),
        Step("grasp", ("cube1", "grasp0", "robot1")),
    ]
    with pytest.raises(Contradiction):
        regress(kb, steps)
    pre = regress(kb, steps, volatile=("in-reach",))
    assert not any(lit.atom.predicate == "in-reach" and "cube1" in lit.atom.args for lit in pre)
    assert pos("at", "pos-1-1", "robot1") in pre
    # a need of a predicate the model keeps is still a contradiction
    with pytest.raises(Contradiction):
        regress(
            kb,
            [
                Step("place", ("lid1", "pos-1-1", "grasp0", "robot1")),
                Step("place", ("lid1", "pos-1-2", "grasp0", "robot1")),
            ],
            volatile=("in-reach",),
        )
