"""Sampling in the rearrangement scene: what it may draw, and positions drawn again later."""

from __future__ import annotations

import random
from collections.abc import Iterator
from pathlib import Path

import pytest

from domains_store.model import Atom, Position, pos
from domains_store.serialize import loads
from scenarios.catalog import get_scene
from scenarios.vocabulary import DEFAULT_VOCABULARY
from workers.explore.api import volatile_predicates
from workers.explore.completion import focus_objects, ground_preconditions
from workers.explore.config import ExplorerConfig
from workers.explore.context import ExplorationContext
from workers.explore.explorer import Explorer
from workers.explore.generalization import relax_types, repair_key
from workers.explore.observation import observe_state
from workers.explore.sampling import (
    achievable,
    candidate_bindings,
    has_bindings,
    redraw_position,
    relevant_objects,
    sample_position,
    static_predicates,
    transfer_position,
)
from workers.explore.step import Step
from workers.explore.verification import plan_and_execute
from workers.planning.base import PlanResult, PlanStatus
from workers.planning.registry import make_planner
from workers.sim.world import SimWorld
from workers.worlds import open_scene

pytestmark = pytest.mark.sim

PRIOR_C1 = Path(__file__).resolve().parents[2] / "data" / "kb_after_c1.json"
_CONFIG = ExplorerConfig(budget_s=10.0, vocabulary=DEFAULT_VOCABULARY)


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
    assert has_bindings(
        kb, "place", ["cube1", "container1"], near_table, vocabulary=DEFAULT_VOCABULARY
    )
    assert not has_bindings(
        kb, "move", ["cube1", "lid1", "container1"], near_table, vocabulary=DEFAULT_VOCABULARY
    )
    assert has_bindings(kb, "move", ["drawer1", "cube1"], init, vocabulary=DEFAULT_VOCABULARY)
    place = kb.domain.action("place")
    objs = {
        b["?obj"]
        for b in candidate_bindings(kb, place, {}, ["drawer1", "cube1"], init, ("?pos",), init)
    }
    assert objs == {"cube1"}, "a drawer is a part: it is moved, never placed"


def test_a_learned_actions_parameters_take_distinct_objects(scene) -> None:  # type: ignore[no-untyped-def]
    _, _, init = scene
    prior = loads(PRIOR_C1.read_text())
    relaxed = relax_types(
        prior, ["container1", "duck"], ["lid1", "table"], vocabulary=DEFAULT_VOCABULARY
    )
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


def _open_drawer1(world: SimWorld, distance: float) -> None:
    world.execute("nav-in-reach", ["origin", "drawer1", "grasp0", "robot1"])
    world.execute("grasp-part", ["drawer1", "grasp0", "robot1"])
    res = world.execute(
        "move",
        ["drawer1", "grasp0", "robot1"],
        {"?direction": (0.0, -1.0, 0.0), "?distance": distance},
    )
    assert res.success, res.reason


def _in_open_bin(world: SimWorld, xyz: tuple[float, float, float]) -> bool:
    """Over drawer1's bin, behind its front plate, inside its walls, out of the cupboard."""
    (x0, y0, _), (x1, _, _) = world.bounding_box("drawer1")
    corpus_front = world.bounding_box("cupboard")[0][1]
    plate = 0.15  # the handle's stand-off and the front plate
    return x0 + 0.02 < xyz[0] < x1 - 0.02 and y0 + plate < xyz[1] <= corpus_front


def test_a_position_in_a_drawer_is_drawn_again_in_its_open_bin(scene) -> None:  # type: ignore[no-untyped-def]
    world, kb, _ = scene
    start = world.save()
    ctx = ExplorationContext(kb, world, make_planner(), (), random.Random(3), start, _CONFIG)
    drawn = [sample_position(ctx.sampler, ["drawer1"], 0.1) for _ in range(6)]
    assert all(p is not None for p in drawn)
    assert all(redraw_position(ctx.sampler, p.name) is None for p in drawn if p), "closed still"
    assert world.receptacle("drawer1") is None, "a closed drawer has no open bin"
    assert world.receptacle("cupboard") is None
    with pytest.raises(KeyError):
        world.receptacle("nowhere")
    _open_drawer1(world, 0.25)
    assert world.receptacle("drawer1") is not None
    again = [redraw_position(ctx.sampler, p.name) for p in drawn if p]
    assert all(a is not None and a.name not in {p.name for p in drawn if p} for a in again)
    assert all(_in_open_bin(world, a.xyz) for a in again if a), [a.xyz for a in again if a]
    ys = sorted(a.xyz[1] for a in again if a)
    assert ys[-1] - ys[0] > 0.05, "spread over the bin's depth, as the fractions say"
    for p, a in zip(drawn, again, strict=True):
        assert p is not None and a is not None
        assert a.xyz[2] == p.xyz[2], "at the same height"
    world.restore(start)


def _places_inside(world: SimWorld, drawn: list[Position | None], receptacle: str) -> int:
    """How many of `drawn` a navigation and place of the cube in hand put inside `receptacle`,
    each tried from the state now. After: the world is back in that state with none of them."""
    ready = world.save()
    inside = 0
    for p in drawn:
        assert p is not None
        world.restore(ready)
        world.add_position(p)
        ok = all(
            world.execute(skill, args).success
            for skill, args in [
                ("nav-in-reach", ["cube1", p.name, "grasp0", "robot1"]),
                ("place", ["cube1", p.name, "grasp0", "robot1"]),
            ]
        )
        inside += ok and world.holds(Atom("inside", (receptacle, "cube1")))
        world.remove_position(p.name)
    world.restore(ready)
    world.free(ready)
    return inside


def test_a_position_drawn_in_an_open_drawer_lets_a_place_put_the_cube_inside(scene) -> None:  # type: ignore[no-untyped-def]
    world, kb, _ = scene
    start = world.save()
    ctx = ExplorationContext(kb, world, make_planner(), (), random.Random(0), start, _CONFIG)
    _open_drawer1(world, 0.28)
    for skill, args in [
        ("nav-in-reach", ["drawer1", "cube1", "grasp0", "robot1"]),
        ("grasp", ["cube1", "grasp0", "robot1"]),
    ]:
        assert world.execute(skill, args).success, skill
    drawn = [sample_position(ctx.sampler, ["drawer1"], 0.1) for _ in range(20)]
    # the open bin only, not the front plate nor the handle before it, nor the part of the
    # bin still in the cupboard (the drawer's box inflated by 0.1 m: 9 of 40 places inside)
    assert all(p is not None and _in_open_bin(world, p.xyz) for p in drawn)
    inside = _places_inside(world, drawn[:4], "drawer1")
    assert inside >= 2, f"{inside} of 4 places put the cube into the drawer"
    world.restore(start)


def test_a_position_drawn_around_a_container_lets_a_place_put_the_cube_inside(scene) -> None:  # type: ignore[no-untyped-def]
    world, kb, _ = scene
    start = world.save()
    ctx = ExplorationContext(kb, world, make_planner(), (), random.Random(0), start, _CONFIG)
    for skill, args in [
        ("nav-in-reach", ["origin", "lid1", "grasp0", "robot1"]),
        ("grasp", ["lid1", "grasp0", "robot1"]),
    ]:
        assert world.execute(skill, args).success, skill
    (x0, y0, z0), (x1, y1, _) = world.bounding_box("container1")
    drawn = [sample_position(ctx.sampler, ["container1"], 0.1) for _ in range(20)]
    # inside the walls, not the box inflated by 0.1 m on every side (10 of 40 places inside)
    assert all(
        p is not None and x0 < p.xyz[0] < x1 and y0 < p.xyz[1] < y1 and p.xyz[2] > z0 - 0.1
        for p in drawn
    )
    # the lid set down beside, the cube grasped: a place at a drawn position puts it inside
    beside = Position("p-beside", (3.0, -0.2, 0.70))
    world.add_position(beside)
    for skill, args in [
        ("nav-in-reach", ["lid1", "p-beside", "grasp0", "robot1"]),
        ("place", ["lid1", "p-beside", "grasp0", "robot1"]),
        ("nav-in-reach", ["p-beside", "cube1", "grasp0", "robot1"]),
        ("grasp", ["cube1", "grasp0", "robot1"]),
    ]:
        assert world.execute(skill, args).success, skill
    inside = _places_inside(world, drawn[:4], "container1")
    assert inside == 4, f"{inside} of 4 places put the cube into the container"
    world.remove_position("p-beside")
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


def test_a_learned_position_moves_with_the_object_that_takes_its_part(scene) -> None:  # type: ignore[no-untyped-def]
    world, kb, _ = scene
    start = world.save()
    ctx = ExplorationContext(kb, world, make_planner(), (), random.Random(0), start, _CONFIG)
    (lo1, hi1), (lo2, hi2) = world.bounding_box("container1"), world.bounding_box("container2")
    above_c1 = (3.63, -0.2707, hi1[2] + 0.06)  # where (c1) put the cube: above container1
    recorded = {"?container1": "container1", "?cube1": "cube1", "?table": "table"}
    moved = transfer_position(
        ctx.sampler, above_c1, recorded, {"?container1": "container2", "?cube1": "duck"}
    )
    assert moved is not None and moved.name in ctx.positions
    # the same place relative to container2 (same size, 0.5 m further along y)
    assert moved.xyz[0] == pytest.approx(above_c1[0], abs=1e-3)
    assert moved.xyz[1] == pytest.approx(above_c1[1] + (lo2[1] - lo1[1]), abs=1e-3)
    assert moved.xyz[2] == pytest.approx(hi2[2] + 0.06, abs=1e-3)
    # the container keeps its part (only the cube changes): the position stands
    assert transfer_position(ctx.sampler, above_c1, recorded, {"?cube1": "duck"}) is None
    # a point on the table away from the containers is anchored to the table, which stays
    on_table = (3.0, 0.0, 0.64)
    assert transfer_position(ctx.sampler, on_table, recorded, {"?container1": "container2"}) is None


def test_a_fill_is_planned_over_the_focus_objects_first(scene) -> None:  # type: ignore[no-untyped-def]
    world, kb, init = scene
    start = world.save()
    ctx = ExplorationContext(kb, world, make_planner(), (), random.Random(0), start, _CONFIG)
    key = Step("grasp", ("cube1", "grasp0", "robot1"))
    goal = tuple(ground_preconditions(kb, key))
    focus = focus_objects(kb, init, key, goal, ["cube1", "table"])
    assert {"cube1", "robot1", "grasp0", "origin", "table"} <= focus
    assert "lid2" not in focus and "container2" not in focus
    seen: list[int] = []
    solve = ctx.planner.solve

    def counting(task, timeout_s=10.0):  # type: ignore[no-untyped-def]
        seen.append(len(task.objects))
        return solve(task, timeout_s)

    ctx.planner.solve = counting  # type: ignore[method-assign]
    result = ctx.plan(kb, init, goal, focus)
    assert result.solved and result.plan[0][0] == "nav-in-reach"
    assert len(seen) == 1 and seen[0] < len(tuple(kb.all_objects()))
    # a focus that leaves out what the plan needs (the lid to reach) falls back to all
    seen.clear()
    lid_goal = tuple(ground_preconditions(kb, Step("grasp", ("lid1", "grasp0", "robot1"))))
    result = ctx.plan(kb, init, lid_goal, {"cube1", "robot1"})
    assert result.solved and len(seen) == 2 and ctx.counters["planner_focus_misses"] == 1


def test_a_learned_step_that_keeps_failing_is_repaired_with_a_fresh_position() -> None:
    prior = loads(PRIOR_C1.read_text())
    meta = next(m for m in prior.domain.meta_actions if m.action.name.startswith("place-on"))
    record = dict(meta.parameterizations[0])
    args = tuple(record[p.name] for p in meta.action.parameters)
    key = repair_key(prior, Step(meta.action.name, args), vocabulary=DEFAULT_VOCABULARY)
    assert key is not None and key.action == meta.action.name
    given = dict(key.given)
    positions = [p.name for p in meta.action.parameters if p.type == "position"]
    assert positions and not set(positions) & set(given), "its position is drawn anew"
    assert len(given) == len(meta.action.parameters) - len(positions)
    assert (
        repair_key(
            prior, Step("grasp", ("cube1", "grasp0", "robot1")), vocabulary=DEFAULT_VOCABULARY
        )
        is None
    )
    assert repair_key(prior, None, vocabulary=DEFAULT_VOCABULARY) is None


def test_learned_actions_are_drawn_as_key_actions_only_when_asked(scene) -> None:  # type: ignore[no-untyped-def]
    world, _, init = scene
    prior = loads(PRIOR_C1.read_text())
    vocabulary = get_scene("rearrangement").vocabulary
    cfg = ExplorerConfig(budget_s=10.0, deny_scene_skills=True, vocabulary=vocabulary)
    ctx = ExplorationContext(prior, world, make_planner(), (), random.Random(0), world.save(), cfg)
    explorer = Explorer(ctx)
    explorer.init = init
    relevant = ("container1", "cube1", "lid1", "table")
    basic = explorer._allowed_actions(prior, relevant)
    both = explorer._allowed_actions(prior, relevant, learned=True)
    assert set(basic) <= {"place", "move"}, "navigation and grasps are deny-listed"
    assert set(both) - set(basic) == {m.name for m in prior.domain.meta_actions}


def test_no_plan_reaches_from_a_place_it_left_and_such_a_plan_fails_as_it_is(scene) -> None:  # type: ignore[no-untyped-def]
    world, kb, _ = scene
    start = world.save()
    planner = make_planner()
    goal = (pos("in-hand", "cube1", "robot1"),)
    volatile = volatile_predicates(kb)
    init = observe_state(world, kb, sorted(o for o, _ in kb.all_objects()), volatile)
    assert [a for a in init if a.predicate == "at"] == [Atom("at", ("origin", "robot1"))]
    # Walking to the lid forgets reaching anything else, so the model has no such plan:
    bad = (
        ("nav-in-reach", "origin", "cube1", "grasp0", "robot1"),
        ("nav-in-reach", "cube1", "lid1", "grasp0", "robot1"),
        ("grasp", "cube1", "grasp0", "robot1"),
    )
    state = init
    for step in bad[:2]:
        state = kb.domain.action(step[0]).ground(step[1:]).apply(state)
    assert not kb.domain.action("grasp").ground(bad[2][1:]).applicable(state)

    class Given:
        name = "given"

        def solve(self, task, timeout_s=10.0):  # type: ignore[no-untyped-def]
            return PlanResult(PlanStatus.SOLVED, bad, 0.0)

        def close(self) -> None:
            pass

    # ...and one given from outside runs as it is, with nothing planned again: it fails
    run = plan_and_execute(kb, world, goal, Given(), start, volatile)  # type: ignore[arg-type]
    assert run.outcome == "failed_execution" and "out of reach" in run.message
    assert run.steps == bad
    # the robot's own plan walks back to the cube
    run = plan_and_execute(kb, world, goal, planner, start, volatile)
    assert run.outcome == "reached", run.message
    planner.close()
    world.restore(start)


def test_relevant_objects_are_those_near_the_goal_in_the_initial_state(scene) -> None:  # type: ignore[no-untyped-def]
    world, kb, _ = scene
    start = world.save()
    goal = ["container2", "cube1"]
    before = relevant_objects(world, start, kb, goal, 0.1)
    assert "lid1" not in before
    # a phase's last run leaves the cube on container1's lid
    lo, hi = world.bounding_box("container1")
    world.add_position(Position("p-test", ((lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, hi[2] + 0.06)))
    for skill, args in [
        ("nav-in-reach", ["origin", "cube1", "grasp0", "robot1"]),
        ("grasp", ["cube1", "grasp0", "robot1"]),
        ("nav-in-reach", ["cube1", "p-test", "grasp0", "robot1"]),
        ("place", ["cube1", "p-test", "grasp0", "robot1"]),
    ]:
        assert world.execute(skill, args).success, skill
    assert "lid1" in world.objects_near(goal, 0.1), "the cube is next to container1 now"
    assert relevant_objects(world, start, kb, goal, 0.1) == before
    world.remove_position("p-test")
    world.restore(start)


def test_a_goal_object_bias_draws_bindings_that_name_a_goal_entity(scene) -> None:  # type: ignore[no-untyped-def]
    from workers.explore.sampling import sample_action

    world, kb, init = scene
    start = world.save()
    ctx = ExplorationContext(kb, world, make_planner(), (), random.Random(5), start, _CONFIG)
    relevant = ["cube1", "lid1", "container1", "drawer1", "table"]

    def grasped(bias: float) -> list[str]:
        out = []
        for _ in range(40):
            step = sample_action(
                ctx.sampler,
                kb,
                "grasp",
                {},
                relevant,
                init,
                0.1,
                prefer=["cube1"],
                prefer_object_probability=bias,
            )
            assert step is not None
            out.append(step.args[0])
        return out

    assert set(grasped(1.0)) == {"cube1"}, "every binding names the goal entity"
    assert len(set(grasped(0.0))) > 1, "without the bias any graspable object is drawn"
    # no binding names a preferred entity: the bias leaves the choice as it was
    step = sample_action(
        ctx.sampler,
        kb,
        "grasp",
        {},
        ["lid1"],
        init,
        0.1,
        prefer=["cube1"],
        prefer_object_probability=1.0,
    )
    assert step is not None and step.args[0] == "lid1"
    world.restore(start)
