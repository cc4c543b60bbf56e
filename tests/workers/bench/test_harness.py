"""The evaluation harness: a tiny grid writes its three outputs and resumes."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from workers.bench.explore import grid, read_results, run_grid, write_report
from workers.bench.report import ratios_vs, summarize

pytestmark = [pytest.mark.sim, pytest.mark.slow]


def test_tiny_grid_writes_outputs_and_resumes(tmp_path: Path) -> None:
    methods, scenarios = ["OFL", "MCTS"], ["a"]
    cells = grid(methods, scenarios, runs=2)
    rows = run_grid(cells, budget_s=2.0, out=tmp_path, jobs=1)
    assert len(rows) == 4
    assert {(r["method"], r["seed"]) for r in rows} == {(m, s) for m in methods for s in (0, 1)}
    for r in rows:
        assert set(r) >= {
            "method",
            "scenario",
            "seed",
            "success",
            "time_to_success_s",
            "sim_time_s",
            "planner_s",
            "iterations",
        }
        assert r["wall_s"] < 60
        # the process's peak memory (a PyBullet scene and the planner: tens of MiB at least)
        assert 50 < r["peak_rss_mib"] < 4096 and r["planner_peak_rss_mib"] >= 0
    write_report(tmp_path, methods, scenarios, budget_s=2.0)
    assert (tmp_path / "table.md").read_text().startswith("| scenario | method |")
    assert "peak RSS (MiB)" in (tmp_path / "table.md").read_text()
    assert (tmp_path / "figure.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    lines = (tmp_path / "results.jsonl").read_text().splitlines()
    assert len(lines) == 4 and all(json.loads(line) for line in lines)
    # A second invocation finds everything done and runs nothing.
    seen: list[dict] = []
    again = run_grid(cells, budget_s=2.0, out=tmp_path, jobs=1, on_row=seen.append)
    assert seen == [] and len(again) == 4
    # Adding a run resumes with just that one.
    more = run_grid(
        grid(methods, scenarios, runs=3), budget_s=2.0, out=tmp_path, jobs=1, on_row=seen.append
    )
    assert len(seen) == 2 and len(more) == 6
    assert len(read_results(tmp_path / "results.jsonl")) == 6


def test_summary_and_ratios() -> None:
    rows = [
        {
            "method": "OFL",
            "scenario": "a",
            "seed": s,
            "success": True,
            "time_to_success_s": t,
            "wall_s": t,
            "execution_s": t / 2,
            "planner_s": t / 4,
        }
        for s, t in enumerate((1.0, 2.0, 3.0))
    ] + [
        {
            "method": "MCTS",
            "scenario": "a",
            "seed": 0,
            "success": True,
            "time_to_success_s": 10.0,
            "wall_s": 10.0,
            "execution_s": 9.0,
            "planner_s": 0.0,
        },
        {
            "method": "MCTS",
            "scenario": "a",
            "seed": 1,
            "success": False,
            "time_to_success_s": None,
            "wall_s": 20.0,
            "execution_s": 18.0,
            "planner_s": 0.0,
        },
    ]
    summary = summarize(rows, ["OFL", "MCTS"], ["a"])
    ofl = next(s for s in summary if s["method"] == "OFL")
    assert ofl["successes"] == 3 and ofl["median"] == 2.0 and ofl["sim_share"] == pytest.approx(0.5)
    (ratio,) = ratios_vs(summary, "MCTS")
    assert ratio["method"] == "OFL"
    assert ratio["success_ratio"] == pytest.approx(1.0 / 0.5)
    assert ratio["time_ratio"] == pytest.approx(2.0 / 10.0)


def test_rows_say_reached_and_learned_and_priors_can_be_overridden(tmp_path: Path) -> None:
    from workers.bench.explore import prior_of
    from workers.bench.report import learned, markdown_table, reached

    assert prior_of("c2") == "c1" and prior_of("b") is None
    assert prior_of("b", {"b": "c1"}) == "c1" and prior_of("c2", {"c2": None}) is None
    rows = run_grid(grid(["OFL"], ["a"], runs=1), budget_s=2.0, out=tmp_path, jobs=1)
    (row,) = rows
    assert {"reached", "learned", "prior"} <= set(row) and row["prior"] is None
    assert row["success"] == row["learned"], "ours succeed only by learning"
    old = {"success": True, "status": "extended", "solved_by_planning_after": False}
    assert reached(old) and not learned(old), "an old row that did not re-plan is not learned"
    table = markdown_table(summarize(rows, ["OFL"], ["a"]))
    assert "| reached | learned |" in table
