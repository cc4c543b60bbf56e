"""`metaskill bench api`'s CPU accounting and endpoint choice (the run itself needs a server)."""

from __future__ import annotations

import os
import time

import pytest

from metaskill.commands import bench_api


def test_cpu_of_this_process_and_per_request_report() -> None:
    before = bench_api._tree_cpu_s(os.getpid())
    t = time.process_time()
    while time.process_time() - t < 0.05:  # burn some CPU
        pass
    after = bench_api._tree_cpu_s(os.getpid())
    assert after > before >= 0
    assert bench_api._cpu_s(2**22 + 12345) == 0.0  # no such process
    assert bench_api._cpu_report({"server": 1.0}, {"server": 1.5}, 1000) == {"server_us": 500.0}
    assert set(bench_api._cpu_by_name(("no-such-process-name",))) == {"no-such-process-name"}


def test_unknown_endpoint_is_refused_before_anything_starts() -> None:
    with pytest.raises(ValueError, match="unknown endpoints"):
        bench_api.run_api_benchmark(only=("post_goals", "get_everything"))


def test_fast_submit_from_the_environment(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("METASKILL_FAST_SUBMIT", "both")
    assert bench_api._fast_submit_from_env() == (False, True)
    monkeypatch.setenv("METASKILL_FAST_SUBMIT", "1")
    assert bench_api._fast_submit_from_env() == (True,)
    monkeypatch.delenv("METASKILL_FAST_SUBMIT")
    assert bench_api._fast_submit_from_env() == (False,)


def test_both_ways_side_by_side() -> None:
    def figures(p50: float, p99: float, rate: float, cpu: float) -> dict[str, object]:
        return {
            "p50_ms": p50,
            "p99_ms": p99,
            "req_per_s": rate,
            "cpu_per_request": {"server_us": cpu},
        }

    report = {"post_goals": figures(8, 30, 400, 2000), "post_goals_fast": figures(4, 9, 900, 700)}
    assert bench_api._side_by_side(report, ("post_goals", "get_domains")) == {
        "post_goals": "p50 8 / 4 ms, p99 30 / 9 ms, 400 / 900 req/s, "
        "server CPU 2000 / 700 us a request (plain / fast)"
    }
