"""The simulation benchmark: scene build, state restore, the (c1) oracle, skill speed."""

from __future__ import annotations

import statistics
import time
from collections import defaultdict
from collections.abc import Callable

from scenarios.catalog import get_scene
from scenarios.table import get_scenario, list_scenarios
from workers.execution import execute_step
from workers.sim.oracle import open_for


def _build_times(repeats: int) -> tuple[float, float, float]:
    """Seconds to build the scene (connect and load) the first time in a process, then on
    average, and on average to open it (build, settle, KB)."""
    import pybullet
    import pybullet_data

    from scenarios.rearrangement import load_rearrangement
    from workers.sim.builder import build

    scene = get_scene(get_scenario("c1").scene)
    spec = load_rearrangement(scene)
    builds, opens = [], []
    for _ in range(repeats + 1):
        t0 = time.perf_counter()
        client = pybullet.connect(pybullet.DIRECT)
        build(pybullet, client, spec, None, pybullet_data.getDataPath())
        builds.append(time.perf_counter() - t0)
        pybullet.disconnect(physicsClientId=client)
        t0 = time.perf_counter()
        world, _ = open_for(get_scenario("c1"))
        opens.append(time.perf_counter() - t0)
        world.close()
    return builds[0], statistics.mean(builds[1:]), statistics.mean(opens[1:])


def _restore_times(n: int) -> tuple[float, float, float]:
    """Mean ms of one restore, alternating between the initial state and a state after the
    first skills (so every restore has work to do): pybullet's restoreState alone,
    SimWorld.restore to an empty hand, and SimWorld.restore to an object in the hand."""
    world, _ = open_for(get_scenario("c1"))
    try:
        b, client = world.core.b, world.core.client
        raw_a = b.saveState(physicsClientId=client)
        empty = world.save()
        world.execute("nav-in-reach", ["origin", "cube1", "grasp0", "robot1"])
        raw_b = b.saveState(physicsClientId=client)
        moved = world.save()
        world.execute("grasp", ["cube1", "grasp0", "robot1"])
        holding = world.save()

        def timed(fn: Callable[[int], None], a: int, c: int) -> float:
            t0 = time.perf_counter()
            for i in range(n):
                fn(a if i % 2 else c)
            return (time.perf_counter() - t0) / n * 1e3

        t_raw = timed(lambda s: b.restoreState(stateId=s, physicsClientId=client), raw_a, raw_b)
        t_world = timed(world.restore, empty, moved)
        t_held = timed(world.restore, holding, empty)
    finally:
        world.close()
    return t_raw, t_world, t_held


def _oracle_runs(repeats: int) -> tuple[float, dict[str, dict[str, float]], float]:
    """(c1) oracle wall seconds (mean), per-skill simulated and wall seconds over all
    oracles, and raw stepping speed (steps per wall second) of the scene."""
    per: dict[str, list[float]] = defaultdict(lambda: [0.0, 0.0, 0.0])
    c1_walls: list[float] = []
    for _ in range(repeats):
        for sc in list_scenarios("rearrangement"):  # the figures stay the paper scene's
            world, kb = open_for(sc)
            try:
                t_start = time.perf_counter()
                for i, st in enumerate(sc.oracle):
                    sim0, t0 = world.sim_time_s, time.perf_counter()
                    rep = execute_step(world, kb, st.step, dict(st.continuous) or None, index=i)
                    acc = per[st.step[0]]
                    acc[0] += world.sim_time_s - sim0
                    acc[1] += time.perf_counter() - t0
                    acc[2] += 1
                    if not rep.success:
                        raise RuntimeError(f"oracle {sc.id} failed at step {i}: {rep.reason}")
                if sc.id == "c1":
                    c1_walls.append(time.perf_counter() - t_start)
            finally:
                world.close()
    world, _ = open_for(get_scenario("c1"))
    try:
        t0 = time.perf_counter()
        world.core.step(2000)
        rate = 2000 / (time.perf_counter() - t0)
    finally:
        world.close()
    skills = {
        name: {
            "calls": int(v[2]),
            "sim_s_per_call": round(v[0] / v[2], 3),
            "wall_s_per_call": round(v[1] / v[2], 4),
            "sim_s_per_wall_s": round(v[0] / v[1], 1) if v[1] > 0 else 0.0,
        }
        for name, v in sorted(per.items())
    }
    return statistics.mean(c1_walls), skills, rate


def run_sim_benchmark(repeats: int = 3, restores: int = 2000) -> dict[str, object]:
    """All figures of `metaskill bench sim`."""
    first_s, build_s, open_s = _build_times(repeats)
    t_raw, t_world, t_held = _restore_times(restores)
    c1_wall, skills, rate = _oracle_runs(repeats)
    return {
        "scene_build_first_s": round(first_s, 4),
        "scene_build_s": round(build_s, 4),
        "scene_open_s": round(open_s, 4),
        "restore_state_ms": round(t_raw, 4),
        "world_restore_ms": round(t_world, 4),
        "world_restore_holding_ms": round(t_held, 4),
        "c1_oracle_wall_s": round(c1_wall, 4),
        "steps_per_wall_s": round(rate),
        "skills": skills,
    }
