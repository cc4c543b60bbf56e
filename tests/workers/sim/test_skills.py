"""Each skill succeeds where it should and fails cleanly, with a reason, where it should."""

from __future__ import annotations

import pytest

from domains_store.model import Position
from tests.workers.sim.conftest import Sim
from workers.sim.reach import plan_place

pytestmark = pytest.mark.sim

R = "robot1"


def _grasped(sim: Sim, obj: str, gid: str = "grasp0") -> None:
    sim.run("nav-in-reach", "origin", obj, gid, R)
    assert sim.holds("in-reach", obj, R)
    z0 = sim.world.bounding_box(obj)[0][2]
    sim.run("grasp", obj, gid, R)
    assert sim.holds("in-hand", obj, R)
    assert sim.holds("grasped-with", obj, gid, R)
    assert not sim.holds("empty-hand", R)
    assert sim.world.bounding_box(obj)[0][2] > z0 + 0.05, "a grasped object is lifted"


@pytest.mark.parametrize(
    ("obj", "gid"),
    [
        ("cube1", "grasp0"),
        ("lego", "grasp0"),
        ("duck", "grasp0"),
        ("can", "grasp0"),
        ("can", "grasp1"),
        ("tall_box", "grasp0"),
        ("tall_box", "grasp1"),
    ],
)
def test_grasp_objects(fresh: Sim, obj: str, gid: str) -> None:
    _grasped(fresh, obj, gid)


@pytest.mark.parametrize("lid", ["lid1", "lid2"])
def test_grasp_lid_by_its_handle(fresh: Sim, lid: str) -> None:
    _grasped(fresh, lid)
    core = fresh.world.core
    tcp = core.robot.tcp_pose()[0]
    plate, _ = core.pose(core.entity(lid))
    handle = (plate[0], plate[1], plate[2] + 0.04)
    assert max(abs(a - b) for a, b in zip(tcp, handle, strict=True)) < 0.01
    assert not fresh.holds("on", lid.replace("lid", "container"), lid)


def test_place_on_table_and_cupboard(fresh: Sim) -> None:
    _grasped(fresh, "cube1")
    p = Position("t-table", (2.7, 0.05, 0.70))
    fresh.run("nav-in-reach", "cube1", p, "grasp0", R)
    assert fresh.holds("in-reach", "t-table", R)
    fresh.run("place", "cube1", p, "grasp0", R)
    assert fresh.holds("empty-hand", R)
    assert fresh.holds("on", "table", "cube1")
    (x0, y0, _), (x1, y1, _) = fresh.world.bounding_box("cube1")
    assert abs((x0 + x1) / 2 - 2.7) < 0.02 and abs((y0 + y1) / 2 - 0.05) < 0.02
    fresh.run("nav-in-reach", "t-table", "cube1", "grasp0", R)
    fresh.run("grasp", "cube1", "grasp0", R)
    q = Position("t-cupboard", (0.05, 1.45, 0.70))
    fresh.run("nav-in-reach", "cube1", q, "grasp0", R)
    fresh.run("place", "cube1", q, "grasp0", R)
    assert fresh.holds("on", "cupboard", "cube1")
    assert not fresh.holds("on", "table", "cube1")


def test_place_on_a_shelf_board(fresh: Sim) -> None:
    _grasped(fresh, "tall_box", "grasp1")
    p = Position("t-shelf", (0.0, -1.46, 0.688))
    fresh.run("nav-in-reach", "tall_box", p, "grasp0", R)
    fresh.run("place", "tall_box", p, "grasp1", R)
    assert fresh.holds("inside", "shelf", "tall_box")
    bottom = fresh.world.bounding_box("tall_box")[0][2]
    assert bottom == pytest.approx(0.578, abs=0.01), "stands on the third board"


def test_an_empty_hand_gets_in_reach_of_a_shelf_position_it_could_place_at(fresh: Sim) -> None:
    """Only the horizontal hand reaches into the shelf: with nothing in it, the robot still
    gets in reach of where it could place the tall box, as the model lets a plan go there
    first (in (b), re-planned with more knowledge) and then fetch the box."""
    p = Position("t-compartment", (-0.2692, -1.5708, 1.244))
    fresh.run("nav-in-reach", "origin", p, "grasp0", R)
    assert fresh.holds("in-reach", "t-compartment", R)
    fresh.run("nav-in-reach", "t-compartment", "tall_box", "grasp1", R)
    fresh.run("grasp", "tall_box", "grasp1", R)
    fresh.run("nav-in-reach", "tall_box", p, "grasp0", R)
    fresh.run("place", "tall_box", p, "grasp1", R)
    assert fresh.holds("inside", "shelf", "tall_box")


def test_place_inside_a_container(fresh: Sim) -> None:
    _grasped(fresh, "lid2")
    p = Position("t-lid2", (3.0, -0.2, 0.70))
    fresh.run("nav-in-reach", "lid2", p, "grasp0", R)
    fresh.run("place", "lid2", p, "grasp0", R)
    assert fresh.holds("on", "table", "lid2")
    fresh.run("nav-in-reach", "t-lid2", "cube1", "grasp0", R)
    fresh.run("grasp", "cube1", "grasp0", R)
    q = Position("t-c2", (3.5, 0.25, 0.675))
    fresh.run("nav-in-reach", "cube1", q, "grasp0", R)
    fresh.run("place", "cube1", q, "grasp0", R)
    assert fresh.holds("inside", "container2", "cube1")


def test_a_place_position_inside_the_table_top_is_raised_and_placed_on_it(fresh: Sim) -> None:
    """3 cm inside the table top the open hand collides: the position is raised to the first
    clear height and the cube set down from there (the authors' arm stopped at the contact)."""
    _grasped(fresh, "cube1")
    top = fresh.world.bounding_box("table")[1][2]
    p = Position("t-in-table", (2.75, -0.15, top - 0.03))
    core = fresh.world.core
    fresh.run("nav-in-reach", "cube1", p, "grasp0", R)
    plan = plan_place(core, p.xyz)
    assert plan is not None and plan.pos[2] > p.xyz[2], "planned above the requested height"
    assert plan.pos[:2] == p.xyz[:2] and plan.pos[2] - p.xyz[2] <= 0.16 + 1e-9
    fresh.run("place", "cube1", p, "grasp0", R)
    assert fresh.holds("on", "table", "cube1")


def test_a_clear_place_position_is_not_raised(fresh: Sim) -> None:
    """Raising only clears collisions: a position in free space is planned where it is."""
    _grasped(fresh, "cube1")
    top = fresh.world.bounding_box("table")[1][2]
    p = Position("t-above-table", (2.75, -0.15, top + 0.04))
    fresh.run("nav-in-reach", "cube1", p, "grasp0", R)
    plan = plan_place(fresh.world.core, p.xyz)
    assert plan is not None and plan.pos == p.xyz


def test_move_opens_and_closes_a_drawer(fresh: Sim) -> None:
    assert not fresh.holds("open", "drawer1")
    _ = fresh.run("nav-in-reach", "origin", "drawer1", "grasp0", R)
    fresh.run("grasp-part", "drawer1", "grasp0", R)
    assert fresh.holds("in-hand", "drawer1", R)
    fresh.run("move", "drawer1", "grasp0", R, **{"?direction": (0.0, -1.0, 0.0), "?distance": 0.28})
    assert fresh.holds("open", "drawer1")
    assert fresh.holds("empty-hand", R)
    assert not fresh.holds("open", "drawer2")
    fresh.run("nav-in-reach", "drawer1", "drawer1", "grasp0", R)
    fresh.run("grasp-part", "drawer1", "grasp0", R)
    res = fresh.world.execute(
        "move", ["drawer1", "grasp0", R], {"?direction": (0.0, 1.0, 0.0), "?distance": 0.35}
    )
    assert res.success, res.reason
    assert "stopped" in res.reason, "pushing beyond the end stop is force bounded"
    assert not fresh.holds("open", "drawer1")


# --- failures --------------------------------------------------------------------------


def _snapshot(sim: Sim) -> tuple[object, ...]:
    c = sim.world.core
    return (
        sim.world.state(),
        tuple((n, c.pose(e)) for n, e in c.entities.items()),
        c.robot.base_pose(),
    )


def test_grasp_out_of_reach_fails_and_changes_nothing(fresh: Sim) -> None:
    before, t = _snapshot(fresh), fresh.world.sim_time_s
    res = fresh.world.execute("grasp", ["cube1", "grasp0", R])
    assert not res.success
    assert "out of reach" in res.reason
    assert _snapshot(fresh) == before and fresh.world.sim_time_s == t


def test_grasp_without_such_grasp_fails(fresh: Sim) -> None:
    fresh.run("nav-in-reach", "origin", "cube1", "grasp0", R)
    res = fresh.world.execute("grasp", ["cube1", "grasp1", R])
    assert not res.success and "no grasp grasp1" in res.reason


def test_grasp_with_a_full_hand_fails_cleanly(fresh: Sim) -> None:
    _grasped(fresh, "cube1")
    fresh.run("nav-in-reach", "cube1", "lego", "grasp0", R)
    before = _snapshot(fresh)
    res = fresh.world.execute("grasp", ["lego", "grasp0", R])
    assert not res.success
    assert "not empty" in res.reason and "cube1" in res.reason
    assert _snapshot(fresh) == before
    assert fresh.holds("in-hand", "cube1", R)


def test_place_at_an_unreachable_point_fails_cleanly(fresh: Sim) -> None:
    _grasped(fresh, "cube1")
    before = _snapshot(fresh)
    far = Position("t-far", (3.0, 0.0, 2.2))
    res = fresh.world.execute("place", ["cube1", far, "grasp0", R])
    assert not res.success and "out of reach" in res.reason
    assert fresh.holds("in-hand", "cube1", R) and fresh.holds("grasped-with", "cube1", "grasp0", R)
    assert not fresh.holds("in-reach", "t-far", R)
    assert _snapshot(fresh)[1:] == before[1:]


def test_navigation_without_a_reachable_pose_fails_and_stays(fresh: Sim) -> None:
    pose = fresh.world.core.robot.base_pose()
    res = fresh.world.execute(
        "nav-in-reach", ["origin", Position("t-sky", (1.0, 1.0, 3.0)), "grasp0", R]
    )
    assert not res.success and "no collision-free pose" in res.reason
    assert fresh.world.core.robot.base_pose() == pytest.approx(pose)


def test_move_without_the_part_in_hand_fails(fresh: Sim) -> None:
    res = fresh.world.execute(
        "move", ["drawer1", "grasp0", R], {"?direction": (0.0, -1.0, 0.0), "?distance": 0.2}
    )
    assert not res.success and "not holding drawer1" in res.reason


def test_cannot_drive_while_holding_a_drawer(fresh: Sim) -> None:
    fresh.run("nav-in-reach", "origin", "drawer1", "grasp0", R)
    fresh.run("grasp-part", "drawer1", "grasp0", R)
    res = fresh.world.execute("nav-at", ["drawer1", "table", R])
    assert not res.success and "part" in res.reason
    assert fresh.holds("in-hand", "drawer1", R)
    # the model says so too: `holding-part` holds, and navigation needs its absence
    assert fresh.holds("holding-part", R)
    navs = [a for a in fresh.kb.domain.actions if a.name.startswith("nav-")]
    assert navs and all(
        any(not lit.positive and lit.atom.predicate == "holding-part" for lit in a.preconditions)
        for a in navs
    )


def test_each_grasp_takes_its_own_kind_of_item(fresh: Sim) -> None:
    fresh.run("nav-in-reach", "origin", "drawer1", "grasp0", R)
    res = fresh.world.execute("grasp", ["drawer1", "grasp0", R])
    assert not res.success and "grasp-part" in res.reason
    assert fresh.holds("empty-hand", R) and not fresh.holds("holding-part", R)
    fresh.run("nav-in-reach", "drawer1", "cube1", "grasp0", R)
    res = fresh.world.execute("grasp-part", ["cube1", "grasp0", R])
    assert not res.success and "not a part" in res.reason
    fresh.run("grasp", "cube1", "grasp0", R)
    assert not fresh.holds("holding-part", R)


def test_bad_arguments_are_failures_not_crashes(fresh: Sim) -> None:
    for action, args in [
        ("grasp", ["cube1", "grasp7", R]),
        ("grasp", ["nothing", "grasp0", R]),
        ("grasp", ["cube1", "grasp0", "robot2"]),
        ("fly", ["cube1"]),
        ("place", ["cube1", "nowhere", "grasp0", R]),
        ("grasp", ["cube1", R]),
    ]:
        res = fresh.world.execute(action, args)
        assert not res.success and res.reason, (action, args)
