"""Every scenario's oracle reaches its goal with verified effects, deterministically."""

from __future__ import annotations

import pytest

from domains_store.model import HiddenValue
from scenarios.table import Scenario, get_scenario, list_scenarios
from workers.sim.oracle import open_for, run_plan
from workers.sim.world import SimWorld

pytestmark = pytest.mark.sim

#: every shipped scene's scenarios (the paper's room and the workshop)
IDS = [s.id for s in list_scenarios()]


def test_table_has_the_papers_rows_and_e() -> None:
    paper = [s.id for s in list_scenarios("rearrangement")]
    assert paper == ["a", "b", "c1", "c2", "c3", "c4", "d1", "d2", "e"]
    assert [s.id for s in list_scenarios("workshop")] == [f"w{i}" for i in range(1, 8)]
    rows = {s.id: (s.min_length, s.key_actions, s.prior, s.l_max) for s in list_scenarios()}
    assert rows["c1"] == (8, 2, None, 4)
    assert rows["c3"] == (8, 2, "c1", 4)
    assert rows["d1"] == (12, 3, None, 6)
    assert rows["d2"] == (12, 3, "d1", 6)
    assert get_scenario("d1").variant == "d-cube"
    assert get_scenario("c1").demo.params == ({"obj": "lid1"}, {"obj": "cube1"})


def _final(world: SimWorld) -> tuple[object, ...]:
    c = world.core
    poses = tuple((n, c.pose(e)) for n, e in c.entities.items())
    return poses, c.robot.arm_joints(), c.robot.base_pose(), world.sim_time_s


def _run(scenario_id: str, world: SimWorld, kb: object) -> bool:
    """Execute the oracle with verification; True if every step and the goal held."""
    sc = get_scenario(scenario_id)
    conts = [dict(s.continuous) or None for s in sc.oracle]
    report, summary = run_plan(world, kb, sc.plan(), sc.goal_literals(), conts)  # type: ignore[arg-type]
    assert report.failed is None, report.to_json()
    assert summary["steps"] == len(sc.oracle)
    return bool(summary["success"]) and report.goal_reached


@pytest.mark.parametrize("scenario_id", IDS)
def test_oracle_reaches_the_goal_deterministically(scenario_id: str) -> None:
    """Run twice in fresh worlds: both reach the goal with every effect verified, and end in
    exactly the same state at the same simulated time."""
    sc = get_scenario(scenario_id)
    assert len(sc.oracle) >= sc.min_length
    finals = []
    for _ in range(2):
        world, kb = open_for(sc)
        try:
            assert _run(scenario_id, world, kb)
            finals.append(_final(world))
        finally:
            world.close()
    assert finals[0] == finals[1]


def test_a_run_after_restore_repeats_exactly() -> None:
    world, kb = open_for(get_scenario("c1"))
    try:
        s0 = world.save()
        t0 = world.sim_time_s
        assert _run("c1", world, kb)
        first = _final(world)[:3]
        sim_first = world.sim_time_s - t0
        world.restore(s0)
        t1 = world.sim_time_s
        assert _run("c1", world, kb)
        assert _final(world)[:3] == first
        assert world.sim_time_s - t1 == pytest.approx(sim_first)
    finally:
        world.close()


def _oracle_steps(sc: Scenario) -> list[tuple[str, list[str], dict[str, HiddenValue] | None]]:
    """The oracle as (action, arguments, continuous values) for `SimWorld.execute`."""
    return [
        (step[0], list(step[1:]), dict(s.continuous) or None)
        for step, s in zip(sc.plan(), sc.oracle, strict=True)
    ]


@pytest.mark.parametrize("cut", [2, 3, 5])
def test_a_run_resumed_from_a_saved_state_ends_as_the_live_run(cut: int) -> None:
    """(e)'s oracle run straight through, and run to step `cut`, saved, restored and run on,
    end in bit-identical states. Without the solver state renewed after every skill (contact
    caches, the grasp constraint), the restored run differed in the last bits, and a placing
    that depends on them could succeed on one path and fail on the other."""
    sc = get_scenario("e")
    world, _ = open_for(sc)
    try:
        start = world.save()
        steps = _oracle_steps(sc)

        def run(resume_at: int | None) -> tuple[object, ...]:
            world.restore(start)
            for i, (action, args, cont) in enumerate(steps):
                if i == resume_at:
                    mid = world.save()
                    world.restore(mid)
                assert world.execute(action, args, cont).success, (action, args)
            return _final(world)[:3]

        live = run(None)
        assert run(cut) == live
    finally:
        world.close()


def test_a_world_without_pictures_is_the_same_physics() -> None:
    """Opened without the robot's visual meshes (what exploration outside a job does), a
    world runs an oracle to exactly the same end, and refuses to render."""
    import pytest

    from scenarios.catalog import get_scene
    from workers.sim.scene import open_pybullet_scene

    sc = get_scenario("e")
    finals = []
    for pictures in (True, False):
        world, kb = open_pybullet_scene(get_scene(sc.scene), sc.variant, 0, pictures)
        try:
            for p in sc.position_objects():
                kb = kb.with_position(p)
                world.add_position(p)
            assert _run("e", world, kb)
            finals.append(_final(world))
            if not pictures:
                with pytest.raises(RuntimeError, match="without pictures"):
                    world.camera_image(64, 48)
        finally:
            world.close()
    assert finals[0] == finals[1]
