"""The evaluation grid as RQ jobs on real `metaskill worker` processes."""

from __future__ import annotations

import uuid
from pathlib import Path

import pytest
from redis import Redis

from domains_store.db.queue import make_queue
from domains_store.settings import Settings
from tests.app.conftest import Workers, settings_env
from workers.bench.explore import grid, read_results, run_grid_queued

pytestmark = [pytest.mark.sim, pytest.mark.service, pytest.mark.slow]


def test_grid_runs_as_rq_jobs_and_resumes(settings: Settings, tmp_path: Path) -> None:
    # A queue of its own, so the service tests' workers never pick these jobs up.
    mine = settings.model_copy(update={"redis_prefix": f"bench-{uuid.uuid4().hex[:8]}"})
    queue = make_queue(mine, Redis.from_url(mine.resolved_redis_url()))
    workers = Workers(settings_env(mine))
    workers.start()
    try:
        cells = grid(["OFL", "MCTS"], ["a"], runs=1)
        rows = run_grid_queued(cells, budget_s=2.0, out=tmp_path, queue=queue, poll_s=0.2)
    finally:
        workers.stop_all()
    assert sorted((r["method"], r["seed"]) for r in rows) == [("MCTS", 0), ("OFL", 0)]
    assert all(r.get("status") != "error" for r in rows), rows
    assert all(r["scenario"] == "a" and "sim_time_s" in r for r in rows)
    # Nothing left to do: no job is enqueued and the results stay as they are.
    again = run_grid_queued(cells, budget_s=2.0, out=tmp_path, queue=queue, poll_s=0.2)
    assert len(again) == 2 and len(read_results(tmp_path / "results.jsonl")) == 2
    assert queue.count == 0
