"""OFL against the MCTS baseline on the damaged IPC rovers, physics-free (run by hand).

    python -m workers.bench.compare_mcts --ipc-dir DIR --runs 10 --budget 60 [--instances 1 2 3]

`--ipc-dir` is the folder of the IPC domains (default: `METASKILL_IPC_DIR`); they are not part of
the repository.

Each run is `run_goal` from a fresh world and the damaged KB (communicate_soil_data lost its
communicated_soil_data effect), with its own seed, so both methods plan first and then explore
(OFL) or search (MCTS, depth 4 * l_max). Prints per instance and method the successes, the
median and quartiles of time-to-success, and the medians of iterations, of actions executed in
the world and of planner time.
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import statistics
import sys
from collections.abc import Sequence
from pathlib import Path

from workers.bench.damaged import damaged
from workers.bench.report import quartiles
from workers.explore.api import GoalRequest, run_goal
from workers.planning import make_planner

log = logging.getLogger(__name__)

GOALS = {1: "waypoint2", 2: "waypoint0", 3: "waypoint2"}


def one_run(
    ipc_dir: Path, method: str, instance: int, seed: int, budget: float, l_max: int
) -> dict[str, object]:
    """One `run_goal` on a fresh damaged rover; its outcome in a flat dict."""
    world, kb, goal, _, _ = damaged(
        ipc_dir / "rovers-strips-automatic",
        instance,
        "communicate_soil_data",
        "communicated_soil_data",
        f"(communicated_soil_data {GOALS[instance]})",
    )
    planner = make_planner()
    try:
        request = GoalRequest(goal, method=method, budget_s=budget, seed=seed, l_max=l_max)
        out = run_goal(kb, world, request, planner=planner)
    finally:
        planner.close()
        world.close()
    return {
        "method": method,
        "instance": instance,
        "seed": seed,
        "success": out.success,
        "status": out.status,
        "time_to_success_s": out.metrics.get("time_to_success_s"),
        "time_s": out.metrics.get("time_s"),
        "iterations": out.metrics.get("iterations", 0),
        # actions run in the world: what dominates the cost once every action is simulated
        "executed_actions": out.metrics.get("executed_steps", out.metrics.get("expansions", 0)),
        "planner_calls": out.metrics.get("planner_calls", 0),
        "planner_time_s": out.metrics.get("t_planner", 0.0),
        "sequence_length": len(out.sequence),
    }


def table(rows: Sequence[dict[str, object]], runs: int) -> str:
    """A Markdown table: successes, time-to-success quartiles, median iterations, executed
    actions and planner time."""
    lines = [
        "| instance | method | successes | median tts (s) | q1-q3 tts (s) | median iterations "
        "| median executed actions | median planner time (s) |",
        "|---|---|---|---|---|---|---|---|",
    ]
    keys = sorted({(int(str(r["instance"])), str(r["method"])) for r in rows})
    for instance, method in keys:
        group = [r for r in rows if r["instance"] == instance and r["method"] == method]
        ok = [float(str(r["time_to_success_s"])) for r in group if r["success"]]
        its = [float(str(r["iterations"])) for r in group]
        acts = [float(str(r["executed_actions"])) for r in group]
        plan_t = [float(str(r["planner_time_s"])) for r in group]
        if ok:
            q1, q2, q3 = quartiles(ok)
            tts, iqr = f"{q2:.3f}", f"{q1:.3f}-{q3:.3f}"
        else:
            tts, iqr = "-", "-"
        lines.append(
            f"| {instance} | {method} | {len(ok)}/{runs} | {tts} | {iqr} | "
            f"{statistics.median(its):.0f} | {statistics.median(acts):.0f} | "
            f"{statistics.median(plan_t):.3f} |"
        )
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--ipc-dir", type=Path, default=os.environ.get("METASKILL_IPC_DIR"))
    parser.add_argument("--runs", type=int, default=10)
    parser.add_argument("--budget", type=float, default=60.0)
    parser.add_argument("--l-max", type=int, default=4)
    parser.add_argument("--instances", type=int, nargs="+", default=[1, 2, 3])
    parser.add_argument("--methods", nargs="+", default=["OFL", "MCTS"])
    parser.add_argument("--json", action="store_true", help="Also print one JSON line per run.")
    args = parser.parse_args(argv)
    rovers = args.ipc_dir / "rovers-strips-automatic" if args.ipc_dir else None
    if rovers is None or not (rovers / "domain.pddl").is_file():
        parser.error("--ipc-dir (or METASKILL_IPC_DIR) must name the IPC folder with rovers")
    logging.basicConfig(level=logging.WARNING, format="%(message)s")
    log.setLevel(logging.INFO)
    rows: list[dict[str, object]] = []
    for instance in args.instances:
        for method in args.methods:
            for seed in range(args.runs):
                row = one_run(args.ipc_dir, method, instance, seed, args.budget, args.l_max)
                log.info("%s", json.dumps(row))
                rows.append(row)
    if args.json:
        sys.stdout.write("".join(json.dumps(r) + "\n" for r in rows))
    sys.stdout.write(table(rows, args.runs) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
