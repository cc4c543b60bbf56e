"""Sampling in the rearrangement scene: what it may draw, and positions drawn again later."""

from __future__ import annotations

import random
from collections.abc import Iterator
from pathlib import Path

import pytest

from domains_store.model import Atom
from domains_store.serialize import loads
from workers.explore.context import ExplorationContext
from workers.explore.explorer import relax_types
from workers.explore.observation import observe_state
from workers.explore.sampling import (
    achievable,
    candidate_bindings,
    has_bindings,
    redraw_position,
    sample_position,
    static_predicates,
)
from workers.planning.registry import make_planner
from workers.sim.world import SimWorld
from workers.worlds import open_scene

pytestmark = pytest.mark.sim

PRIOR_C1 = Path(__file__).resolve().parents[1] / "data" / "kb_after_c1.json"


@pytest.fixture(scope="module")
def scene() -> Iterator[tuple[SimWorld, object, frozenset[Atom]]]:
    world, kb = open_scene("rearrangement")
    assert isinstance(world, SimWorld)
    init = observe_state(world, kb, ["cube1", "lid1", "container1", "drawer1", "table"])
    yield world, kb, init
    world.close()


def _static(kb, state):  # type: ignore[no-untyped-def]
    static = static_predicates(kb.domain)
    return frozenset(a for a in state if a.predicate in static)


def test_a_grasp_id_the_object_lacks_is_not_achievable(scene) -> None:  # type: ignore[no-untyped-def]
    _, kb, init = scene
    state = _static(kb, init)
    assert achievable(kb.domain, Atom("grasped-with", ("cube1", "grasp0", "robot1")), state)
    assert not achievable(kb.domain, Atom("grasped-with", ("cube1", "grasp1", "robot1")), state)


def test_place_bindings_need_achievable_preconditions(scene) -> None:  # type: ignore[no-untyped-def]
    _, kb, init = scene
    place = kb.domain.action("place")
    relevant = ["cube1", "lid1"]
    without = list(candidate_bindings(kb, place, {}, relevant, _static(kb, init), ("?pos",)))
    with_now = list(
        candidate_bindings(kb, place, {}, relevant, _static(kb, init), ("?pos",), now=init)
    )
    assert {"?obj": "cube1", "?gid": "grasp1", "?rob": "robot1"} in without
    assert {"?obj": "cube1", "?gid": "grasp1", "?rob": "robot1"} not in with_now
    assert {"?obj": "cube1", "?gid": "grasp0", "?rob": "robot1"} in with_now


def test_place_takes_loose_objects_and_move_takes_parts(scene) -> None:  # type: ignore[no-untyped-def]
    world, kb, init = scene
    near_table = observe_state(world, kb, ["cube1", "lid1", "container1", "table"])
    assert has_bindings(kb, "place", ["cube1", "container1"], near_table)
    assert not has_bindings(kb, "move", ["cube1", "lid1", "container1"], near_table)
    assert has_bindings(kb, "move", ["drawer1", "cube1"], init)
    place = kb.domain.action("place")
    objs = {
        b["?obj"]
        for b in candidate_bindings(kb, place, {}, ["drawer1", "cube1"], init, ("?pos",), init)
    }
    assert objs == {"cube1"}, "a drawer is a part: it is moved, never placed"


def test_a_learned_actions_parameters_take_distinct_objects(scene) -> None:  # type: ignore[no-untyped-def]
    _, _, init = scene
    prior = loads(PRIOR_C1.read_text())
    relaxed = relax_types(prior, ["container1", "duck"], ["lid1", "table"])
    meta = next(m for m in relaxed.domain.meta_actions if "inside" in m.action.name)
    relevant = ["container1", "duck", "lid1", "table", "cube1"]
    found = 0
    for b in candidate_bindings(
        relaxed, meta.action, {}, relevant, _static(relaxed, init), ("?pos-1-2",)
    ):
        objects = [v for v in b.values() if v not in {c for c, _ in relaxed.domain.constants}]
        assert len(objects) == len(set(objects)), b
        found += 1
    assert found, "the duck can still play the cube's part"


def test_a_position_is_drawn_again_in_its_entitys_box_as_it_is_now(scene) -> None:  # type: ignore[no-untyped-def]
    world, kb, _ = scene
    start = world.save()
    ctx = ExplorationContext(kb, world, make_planner(), (), random.Random(3), start, 10.0)
    pos = sample_position(ctx, ["drawer1"], 0.1)
    assert pos is not None
    assert redraw_position(ctx, pos.name) is None, "the drawer has not moved"
    world.execute("nav-in-reach", ["origin", "drawer1", "grasp0", "robot1"])
    world.execute("grasp", ["drawer1", "grasp0", "robot1"])
    res = world.execute(
        "move", ["drawer1", "grasp0", "robot1"], {"?direction": (0.0, -1.0, 0.0), "?distance": 0.25}
    )
    assert res.success, res.reason
    again = redraw_position(ctx, pos.name)
    assert again is not None and again.name != pos.name
    dy = again.xyz[1] - pos.xyz[1]
    assert dy == pytest.approx(-0.25, abs=0.03), "the box moved out with the drawer"
    assert again.xyz[0] == pytest.approx(pos.xyz[0], abs=1e-3)
    world.restore(start)


def test_observation_can_leave_out_volatile_predicates(scene) -> None:  # type: ignore[no-untyped-def]
    world, kb, _ = scene
    start = world.save()
    assert world.execute("nav-in-reach", ["origin", "cube1", "grasp0", "robot1"]).success
    objects = ["cube1", "lid1", "container1", "drawer1", "table"]
    full = observe_state(world, kb, objects)
    assert Atom("in-reach", ("cube1", "robot1")) in full
    skipped = observe_state(world, kb, objects, skip=("in-reach",))
    assert skipped == frozenset(a for a in full if a.predicate != "in-reach")
    world.restore(start)
