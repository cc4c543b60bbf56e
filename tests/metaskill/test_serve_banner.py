"""`metaskill serve` says where it listens, on which backends, with how many workers, and when
it is ready."""

from __future__ import annotations

import os
import re
import selectors
import signal
import subprocess
import sys
import time
from pathlib import Path

import httpx

REPO = Path(__file__).resolve().parents[2]


def _lines_until(proc: subprocess.Popen[str], last: str, timeout: float) -> list[str]:
    """stdout lines of `proc` up to and including one starting with `last`."""
    assert proc.stdout is not None
    sel = selectors.DefaultSelector()
    sel.register(proc.stdout, selectors.EVENT_READ)
    lines: list[str] = []
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if not sel.select(timeout=1.0):
            continue
        line = proc.stdout.readline()
        if not line:
            break
        lines.append(line.rstrip("\n"))
        if line.startswith(last):
            return lines
    raise AssertionError(f"no {last!r} line; got {lines}")


def test_serve_prints_a_banner_and_ready(tmp_path: Path) -> None:
    env = {k: v for k, v in os.environ.items() if k not in ("DATABASE_URL", "REDIS_URL")}
    env["PYTHONPATH"] = str(REPO)
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "metaskill",
            "serve",
            "--port",
            "0",
            "--workers",
            "0",
            "--data-dir",
            str(tmp_path / "data"),
        ],
        stdout=subprocess.PIPE,
        text=True,
        env=env,
        cwd=REPO,
        start_new_session=True,
    )
    try:
        lines = _lines_until(proc, "ready", 60)
        first = re.match(
            r"metaskill API on (http://127\.0\.0\.1:(\d+))  \(docs: \1/docs\)", lines[0]
        )
        assert first, lines
        assert int(first.group(2)) > 0  # --port 0 chose a port, and the banner says which
        text = "\n".join(lines)
        assert f"database: SQLite {(tmp_path / 'data' / 'metaskill.sqlite').resolve()}" in text
        assert "queue:    embedded Redis unix://" in text
        assert "workers:  none here: run `metaskill worker`" in text
        assert lines[-1] == "ready"
        assert httpx.get(f"{first.group(1)}/health", timeout=5).status_code == 200
    finally:
        proc.send_signal(signal.SIGTERM)
        try:
            proc.wait(20)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(5)
