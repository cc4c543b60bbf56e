"""`metaskill bench portfolio`: what K processes on one goal buy over one, measured, beside
the prediction from the single runs' times (the expected minimum of K of them)."""

from __future__ import annotations

import itertools
import json
import statistics
import subprocess
import sys
import time
from pathlib import Path
from typing import Annotated, Any

import typer

from metaskill.cli_common import emit, fail, say
from metaskill.commands import resolve
from metaskill.commands.options import JsonOpt, ScenarioIdsOpt, ShortClockOpt


def _run(args: list[str], timeout_s: float) -> tuple[float, bool]:
    """Wall seconds of one `metaskill explore ... --json` process, and whether it learned."""
    t0 = time.perf_counter()
    done = subprocess.run(
        [sys.executable, "-m", "metaskill", "explore", *args, "--json"],
        capture_output=True,
        timeout=timeout_s,
    )
    wall = time.perf_counter() - t0
    try:
        ok = bool(json.loads(done.stdout).get("success")) and done.returncode == 0
    except ValueError:
        ok = False
    return wall, ok


def predicted_min(times: list[float], k: int) -> float:
    """The median, over every k-subset of `times`, of its minimum: what k independent runs
    of these seeds would take, if running them together cost nothing."""
    mins = [min(c) for c in itertools.combinations(times, k)]
    return statistics.median(mins)


def portfolio_bench(
    scenarios: list[str], ks: list[int], runs: int, budget: float, method: str, clock: str
) -> dict[str, Any]:
    """Per scenario: `max(ks) * runs` single runs (seeds 0, 1, ...), their median wall time
    (a failure counts as its whole time), and per k > 1, `runs` portfolios of k consecutive
    seeds with their median wall time, the measured speed-up and the predicted one."""
    report: dict[str, Any] = {"method": method, "budget_s": budget, "clock": clock, "scenarios": {}}
    timeout = budget * 3 + 120
    n_single = max(ks) * runs
    for sc in scenarios:
        base = ["--scenario", sc, "--method", method, "--budget", str(budget), "--clock", clock]
        singles = [_run([*base, "--seed", str(s)], timeout) for s in range(n_single)]
        times = [t for t, _ in singles]
        single_median = statistics.median(times)
        row: dict[str, Any] = {
            "single": {
                "runs": n_single,
                "learned": sum(ok for _, ok in singles),
                "median_wall_s": round(single_median, 3),
                "walls_s": [round(t, 3) for t in times],
            }
        }
        for k in ks:
            if k == 1:
                continue
            members = [
                _run([*base, "--seed", str(r * k), "--portfolio", str(k)], timeout)
                for r in range(runs)
            ]
            measured = statistics.median(t for t, _ in members)
            predicted = predicted_min(times, k)
            row[f"k{k}"] = {
                "runs": runs,
                "learned": sum(ok for _, ok in members),
                "median_wall_s": round(measured, 3),
                "walls_s": [round(t, 3) for t, _ in members],
                "speedup": round(single_median / measured, 3),
                "predicted_median_wall_s": round(predicted, 3),
                "predicted_speedup": round(single_median / predicted, 3),
            }
        report["scenarios"][sc] = row
    return report


bench_app = typer.Typer()


@bench_app.command("portfolio")
def bench_portfolio(
    scenarios: ScenarioIdsOpt = "b,c1",
    k: Annotated[str, typer.Option("--k", help="Portfolio sizes, e.g. 1,2.")] = "1,2",
    runs: Annotated[int, typer.Option(help="Portfolios per size.", min=1)] = 5,
    budget: Annotated[float, typer.Option(help="Seconds per run.", min=1.0)] = 120.0,
    method: Annotated[str, typer.Option(help="Exploration method.")] = "OFL",
    clock: ShortClockOpt = "wall",
    out: Annotated[Path | None, typer.Option(help="Write the report (JSON).")] = None,
    as_json: JsonOpt = False,
) -> None:
    """Median wall time to learn with one process and with portfolios of K (seeds in
    a row), the speed-up, and the speed-up predicted from the single runs' times."""
    try:
        ks = sorted({int(x) for x in k.split(",") if x.strip()})
    except ValueError:
        fail(f"--k: comma-separated sizes, got {k!r}")
    if not ks or min(ks) < 1 or max(ks) > 8:
        fail("--k: sizes from 1 to 8")
    names = resolve.comma_list(scenarios)
    resolve.scenarios(names)
    report = portfolio_bench(names, ks, runs, budget, method.upper(), clock)
    if out is not None:
        out.write_text(json.dumps(report, indent=2))
    if as_json:
        emit(report)
        return
    for sc, row in report["scenarios"].items():
        single = row["single"]
        say(
            f"({sc}) one process: median {single['median_wall_s']} s ({single['learned']}"
            f"/{single['runs']} learned)"
        )
        for key, r in row.items():
            if key == "single":
                continue
            say(
                f"  {key}: median {r['median_wall_s']} s, speed-up {r['speedup']}x "
                f"(predicted {r['predicted_speedup']}x), {r['learned']}/{r['runs']} learned"
            )
