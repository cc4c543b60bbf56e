"""`metaskill bench faults`, short: its own PostgreSQL (or SQLite) and Redis, serve under load,
one fault at a time; every fault loses, duplicates and leaves stuck nothing, and a stopped serve
leaves no process and writes no version."""

from __future__ import annotations

import json

import pytest
from typer.testing import CliRunner

from metaskill.cli import app
from metaskill.commands import bench_faults

pytestmark = [pytest.mark.service, pytest.mark.slow]


def test_short_fault_run_meets_the_targets() -> None:
    faults = ("horse-kill", "serve-kill", "serve-term", "redis-restart", "postgres-stop")
    result = CliRunner().invoke(
        app,
        ["bench", "faults", "--json", "--clients", "6", "--warmup-s", "2", "--after-s", "2",
         "--outage-s", "3", "--drain-s", "90", *(a for f in faults for a in ("--fault", f))],
    )  # fmt: skip
    assert result.exit_code == 0, result.output
    report = json.loads(result.output)
    assert [f["fault"] for f in report["faults"]] == list(faults)
    summary = report["summary"]
    assert set(summary) == {
        *("accepted", "lost", "duplicated", "stuck", "max_recovery_s"),
        *("versions_after_stop", "processes_left"),
    }
    for row in report["faults"]:
        if row["note"] == "SQLite: not run":
            continue
        assert row["accepted"] > 0, row
        assert row["lost"] == row["duplicated"] == row["stuck"] == 0, row
        assert row["recovery_s"] is not None and row["recovery_s"] <= 60, row
        assert row["completed_runs"] > 0, row  # the duplicate count has its evidence
    for stop in report["faults"][1:3]:
        assert stop["versions_after_stop"] == 0 and stop["processes_left"] == 0, stop
    assert summary["lost"] == summary["duplicated"] == summary["stuck"] == 0


def test_unknown_fault_is_refused_before_anything_starts() -> None:
    with pytest.raises(ValueError, match="unknown faults"):
        bench_faults.run_fault_benchmark(faults=("horse-kill", "meteor"))
    result = CliRunner().invoke(app, ["bench", "faults", "--fault", "meteor"])
    assert result.exit_code == 2 and "choose from" in result.output


def test_summary_adds_up_and_keeps_a_missing_recovery() -> None:
    rows = [
        {"accepted": 3, "lost": 0, "duplicated": 0, "stuck": 0, "recovery_s": 2.0,
         "versions_after_stop": None, "processes_left": None},
        {"accepted": 4, "lost": 1, "duplicated": 0, "stuck": 2, "recovery_s": None,
         "versions_after_stop": 0, "processes_left": 1},
    ]  # fmt: skip
    s = bench_faults.summarize(rows)
    assert s["accepted"] == 7 and s["lost"] == 1 and s["stuck"] == 2
    assert s["max_recovery_s"] is None and s["processes_left"] == 1
