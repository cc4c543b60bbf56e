"""The MCTS baseline in simulation: scenario (a), cube on cupboard (needs the sim and the table).

Slow: the search needs several minutes of simulation; skipped where the simulation or the
scenario table is not installed.
"""

from __future__ import annotations

import pytest

from scenarios.vocabulary import DEFAULT_VOCABULARY
from workers.explore.mcts import run_mcts
from workers.worlds import open_scene

pytestmark = [pytest.mark.sim, pytest.mark.slow]

table = pytest.importorskip("scenarios.table")
pytest.importorskip("workers.sim.world")


def test_mcts_reaches_scenario_a() -> None:
    scenario = table.get_scenario("a")
    world, kb = open_scene(table.load_table().scene, scenario.variant, 1)
    goal = scenario.goal_literals()
    try:
        res = run_mcts(
            kb,
            world,
            goal,
            budget_s=900,
            seed=1,
            max_depth=4 * scenario.l_max,
            vocabulary=DEFAULT_VOCABULARY,
        )
        assert res.success, res.to_json()
        assert [s.action for s in res.sequence].count("grasp") >= 1
        assert res.sequence[-1].action in ("place", "move")
        assert res.sim_time_s > 0 and res.max_tree_depth <= 16
        assert res.metrics["saves"] == res.metrics["frees"]
        # The world is back where it started: the cube is not on the cupboard.
        assert not all(world.holds(g.atom) == g.positive for g in goal)
    finally:
        world.close()
