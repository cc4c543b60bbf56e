"""Running a scenario's oracle sequence (or any plan) in a fresh simulated world."""

from __future__ import annotations

import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from domains_store.model import HiddenValue, KnowledgeBase
from scenarios.catalog import get_scene
from scenarios.table import Scenario, get_scenario
from workers import work
from workers.execution import ExecutionReport, execute_plan
from workers.sim.scene import open_pybullet_scene
from workers.sim.world import SimWorld


def open_for(scenario: Scenario, seed: int = 0) -> tuple[SimWorld, KnowledgeBase]:
    """The world of a scenario (its scene in its variant) and a KB knowing its positions."""
    world, kb = open_pybullet_scene(get_scene(scenario.scene), scenario.variant, seed)
    for p in scenario.position_objects():
        kb = kb.with_position(p)
        world.add_position(p)
    return world, kb


def run_plan(
    world: SimWorld,
    kb: KnowledgeBase,
    plan: Sequence[tuple[str, ...]],
    goal: Sequence[Any],
    continuous: Sequence[Mapping[str, HiddenValue] | None] | None = None,
) -> tuple[ExecutionReport, dict[str, object]]:
    """Execute `plan` with verification; the report and a summary with timings (`work_s`: the
    work clock's seconds, the same on any machine however loaded, as exploration's budgets
    count them)."""
    sim0 = world.sim_time_s
    w0 = work.work_seconds()
    t0 = time.perf_counter()
    report = execute_plan(world, kb, plan, goal, continuous=continuous)
    wall = time.perf_counter() - t0
    summary: dict[str, object] = {
        "success": report.success and report.goal_reached,
        "steps": len(report.steps),
        "sim_time_s": round(world.sim_time_s - sim0, 4),
        "wall_s": round(wall, 4),
        "work_s": round(work.work_seconds() - w0, 4),
    }
    return report, summary


def run_oracle(scenario_id: str, snapshot: Path | None = None, seed: int = 0) -> dict[str, object]:
    """Execute scenario `scenario_id`'s oracle in a fresh world; returns
    {"success", "steps", "sim_time_s", "wall_s", "work_s"} plus the execution details."""
    scenario = get_scenario(scenario_id)
    world, kb = open_for(scenario, seed)
    try:
        conts = [dict(s.continuous) if s.continuous else None for s in scenario.oracle]
        report, summary = run_plan(world, kb, scenario.plan(), scenario.goal_literals(), conts)
        if snapshot is not None:
            world.snapshot_png(snapshot)
    finally:
        world.close()
    summary["scenario"] = scenario_id
    summary["execution"] = report.to_json()
    return summary
