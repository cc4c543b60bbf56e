"""The base scene's measured initial facts, the variants, and side-effect-free queries."""

from __future__ import annotations

import pytest

from domains_store.model import Atom
from scenarios.catalog import get_scene
from tests.workers.sim.conftest import Sim
from workers.sim.scene import open_pybullet_scene

pytestmark = pytest.mark.sim

ON_TABLE = ("cube1", "lego", "duck", "can", "tall_box", "container1", "container2")


def test_initial_on_and_inside_facts(fresh: Sim) -> None:
    state = fresh.world.state()
    on = {a.args for a in state if a.predicate == "on"}
    assert on == {("table", x) for x in ON_TABLE} | {("container1", "lid1"), ("container2", "lid2")}
    assert not any(a.predicate == "inside" for a in state)
    assert not any(a.predicate == "open" for a in state)
    assert Atom("empty-hand", ("robot1",)) in state
    assert Atom("at", ("origin", "robot1")) in state
    assert not any(a.predicate in ("in-hand", "grasped-with") for a in state)


def test_static_facts(fresh: Sim) -> None:
    assert fresh.holds("has-grasp", "cube1", "grasp0")
    assert not fresh.holds("has-grasp", "cube1", "grasp1")
    assert fresh.holds("has-grasp", "tall_box", "grasp1")
    assert fresh.holds("has-grasp", "drawer1", "grasp0")
    assert not fresh.holds("has-grasp", "table", "grasp0")
    assert fresh.holds("has-grasp", "origin", "grasp0")  # the authors' typing device


def test_queries_do_not_step_or_move_anything(fresh: Sim) -> None:
    world = fresh.world
    steps, t = world.core.steps, world.sim_time_s
    poses = {n: world.core.pose(e) for n, e in world.core.entities.items()}
    joints = world.core.robot.arm_joints()
    world.state()
    world.holds(Atom("in-reach", ("cube1", "robot1")))
    world.objects_near(["container1", "cube1"], 1.0)
    assert (world.core.steps, world.sim_time_s) == (steps, t)
    assert {n: world.core.pose(e) for n, e in world.core.entities.items()} == poses
    assert world.core.robot.arm_joints() == joints


def test_unknown_names_are_errors(fresh: Sim) -> None:
    with pytest.raises(KeyError):
        fresh.holds("on", "table", "nothing")
    with pytest.raises(KeyError):
        fresh.holds("flying", "cube1")
    with pytest.raises(KeyError):
        fresh.holds("on", "table")
    with pytest.raises(KeyError):
        fresh.holds("at", "p-unknown", "robot1")


def test_positions_are_learned_and_forgotten(fresh: Sim) -> None:
    from domains_store.model import Position

    world = fresh.world
    world.add_position(Position("t-pos", (0.1, 0.2, 0.5)))
    # the robot stands at origin, one place: a position nearby is not where it is
    assert not world.holds(Atom("at", ("t-pos", "robot1")))
    assert world.holds(Atom("at", ("origin", "robot1")))
    assert world.holds(Atom("has-grasp", ("t-pos", "grasp0")))
    world.remove_position("t-pos")
    with pytest.raises(KeyError):
        world.holds(Atom("at", ("t-pos", "robot1")))


def test_objects_near(fresh: Sim) -> None:
    near = fresh.world.objects_near(["container1", "cube1"], 0.1)
    assert set(near) == {"container1", "cube1", "lid1", "table"}
    assert len(fresh.world.objects_near(["container1", "cube1"], 1.0)) > len(near)


def test_extras(fresh: Sim) -> None:
    (x0, _y0, _z0), (x1, _y1, z1) = fresh.world.bounding_box("table")
    assert (round(x0, 2), round(x1, 2), round(z1, 2)) == (2.25, 3.75, 0.63)
    assert fresh.world.arm_base_z == pytest.approx(0.39)
    names = [p.name for p in fresh.world.continuous_parameters("move")]
    assert names == ["?direction", "?distance"]
    assert fresh.world.continuous_parameters("place") == ()


@pytest.mark.parametrize(("variant", "obj"), [("d-cube", "cube1"), ("d-duck", "duck")])
def test_variant_d_puts_the_object_inside_container1_under_its_lid(variant: str, obj: str) -> None:
    world, kb = open_pybullet_scene(get_scene("rearrangement"), variant)
    try:
        assert world.holds(Atom("inside", ("container1", obj)))
        assert world.holds(Atom("on", ("container1", "lid1")))
        # (on table obj) may hold too: the container's floor is within the on-tolerance of
        # the table top, as in the authors' grounding
        assert kb.scene == "rearrangement"
        assert ("drawer1", ("item", "item-graspable", "item-part")) in kb.objects
    finally:
        world.close()


def test_unknown_variant() -> None:
    with pytest.raises(KeyError):
        open_pybullet_scene(get_scene("rearrangement"), "no-such-variant")
