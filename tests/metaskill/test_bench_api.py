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
