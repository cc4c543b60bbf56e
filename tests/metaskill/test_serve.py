"""`metaskill serve` from a clean data folder: SQLite, embedded Redis, migrations, its own
workers; it answers /health and completes a job over real HTTP."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
from pathlib import Path

import httpx
import psutil

from tests.app.conftest import REPO, free_port, wait_for


def test_serve_from_a_clean_data_folder(tmp_path: Path) -> None:
    data = tmp_path / "data"
    port = free_port()
    env = {
        k: v
        for k, v in os.environ.items()
        if k not in ("DATABASE_URL", "REDIS_URL", "METASKILL_API_TOKEN")
    }
    env["PYTHONPATH"] = str(REPO)
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "metaskill",
            "serve",
            "--port",
            str(port),
            "--data-dir",
            str(data),
            "--workers",
            "1",
        ],
        env=env,
        cwd=REPO,
        start_new_session=True,
    )
    base = f"http://127.0.0.1:{port}"
    try:

        def healthy() -> dict | None:
            try:
                r = httpx.get(f"{base}/health", timeout=2)
            except httpx.HTTPError:
                return None
            body = r.json()
            return body if r.status_code == 200 and body["workers"] >= 1 else None

        health = wait_for(healthy, 60, 0.3, "serve /health")
        assert health["database"] == "ok" and health["redis"] == "ok"
        assert (data / "metaskill.sqlite").exists()
        r = httpx.post(f"{base}/goals", json={"scene": "pantry", "goal": "(holding duck)"})
        assert r.status_code == 202, r.text
        status_url = base + r.json()["status_url"]

        def done() -> dict | None:
            job = httpx.get(status_url, timeout=5).json()
            return job if job["status"] in ("succeeded", "failed", "cancelled") else None

        job = wait_for(done, 60, 0.2, "job")
        assert job["status"] == "succeeded", job
        assert job["result"]["outcome"] == "solved_by_planning"
        assert job["result"]["plan"] == [["grasp", "duck"]]
        versions = httpx.get(f"{base}/domains/pantry/versions").json()
        assert versions["head"] == 1
        children = psutil.Process(proc.pid).children(recursive=True)
        assert any("worker" in " ".join(c.cmdline()) for c in children)
    finally:
        proc.send_signal(signal.SIGTERM)
        try:
            proc.wait(20)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(5)
    # serve stops its workers (and the embedded Redis) with it
    _gone, alive = psutil.wait_procs(children, timeout=15)
    assert not alive, alive
