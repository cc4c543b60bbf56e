"""The generalization's cheap test that learned knowledge may reach a goal at all."""

from __future__ import annotations

from pathlib import Path

from domains_store.model import Atom, neg, pos
from domains_store.serialize import loads
from scenarios.vocabulary import DEFAULT_VOCABULARY
from workers.explore.generalization import has_achievers, relax_types

PRIOR_C1 = Path(__file__).resolve().parents[2] / "data" / "kb_after_c1.json"


def test_a_learned_effect_with_objects_that_may_take_its_parts_is_an_achiever() -> None:
    kb = loads(PRIOR_C1.read_text())
    goal = (pos("inside", "container1", "duck"),)
    # the duck has not played the cube's part: nothing may put it inside
    assert not has_achievers(kb, goal, frozenset())
    # relaxed, it may (and the cube itself always could)
    relaxed = relax_types(kb, ("duck",), (), vocabulary=DEFAULT_VOCABULARY)
    assert has_achievers(relaxed, goal, frozenset())
    assert has_achievers(kb, (pos("inside", "container1", "cube1"),), frozenset())


def test_no_action_producing_the_literal_means_no_plan() -> None:
    kb = loads(PRIOR_C1.read_text())
    # (b)'s goal with (c1)'s knowledge: the tall box may be put where the cube was, but the
    # shelf (not of a size to play container1, so not relaxed) cannot hold it
    relaxed = relax_types(kb, ("tall_box",), (), vocabulary=DEFAULT_VOCABULARY)
    assert not has_achievers(relaxed, (pos("inside", "shelf", "tall_box"),), frozenset())
    # a goal literal that holds already needs no achiever
    held = Atom("inside", ("shelf", "tall_box"))
    assert has_achievers(relaxed, (pos("inside", "shelf", "tall_box"),), frozenset({held}))
    # deleting is achieving a negative literal: place undoes in-hand
    in_hand = Atom("in-hand", ("cube1", "robot1"))
    assert has_achievers(kb, (neg("in-hand", "cube1", "robot1"),), frozenset({in_hand}))
    # and no action deletes has-grasp
    grasp = Atom("has-grasp", ("cube1", "grasp0"))
    assert not has_achievers(kb, (neg("has-grasp", "cube1", "grasp0"),), frozenset({grasp}))


def test_a_parameter_used_twice_takes_one_object() -> None:
    kb = loads(PRIOR_C1.read_text())
    # nav-in-reach adds (at ?goal_pos ?rob): robot1 is a constant of type robot
    assert has_achievers(kb, (pos("at", "cube1", "robot1"),), frozenset())
    # a constant in an effect matches only itself; robot types do not fit a navgoal
    assert not has_achievers(kb, (pos("at", "robot1", "robot1"),), frozenset())
