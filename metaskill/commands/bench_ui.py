"""`metaskill bench ui`: how long the web UI's pages take on a long history.

A server (`metaskill serve --workers 0`) runs in its own process over the configured database
and Redis (or SQLite and an embedded Redis in a temporary folder); a domain with `versions`
versions (the pantry knowledge with one more learned position each, as `bench api` stores it)
and `jobs` jobs on it are stored first. Each page is then fetched `requests` times one after
the other over a keep-alive connection (after a few unmeasured fetches, the first of which is
reported too: caches cold), and the time to the whole page is reported as median, p90 and
maximum in milliseconds. The run's rows are deleted
at the end.
"""

from __future__ import annotations

import os
import signal
import statistics
import subprocess
import sys
import tempfile
import time
import uuid
from collections.abc import Callable
from datetime import UTC, datetime, timedelta
from pathlib import Path
from typing import Annotated, Any

import typer

from domains_store.outcomes import JobKind, JobOutcome
from metaskill.cli_common import emit, say

SERVE = (sys.executable, "-m", "metaskill", "serve")
OUTCOMES = (JobOutcome.SOLVED_BY_PLANNING, JobOutcome.LEARNED, JobOutcome.NOT_LEARNED, None)


def _seed_jobs(database_url: str, domain: str, jobs: int, versions: int) -> str:
    """`jobs` finished jobs on `domain` (the newest one learned version `versions`); returns
    the newest job's id."""
    from domains_store.db import make_engine, make_sessionmaker
    from domains_store.db.lifecycle import add_finished
    from domains_store.db.models import JobStatus

    engine = make_engine(database_url)
    sessions = make_sessionmaker(engine)
    t0 = datetime.now(UTC) - timedelta(seconds=jobs)
    newest = ""
    with sessions() as s:
        for i in range(jobs):
            outcome = OUTCOMES[i % len(OUTCOMES)] if i < jobs - 1 else JobOutcome.LEARNED
            failed = outcome in (JobOutcome.NOT_LEARNED, None)
            newest = add_finished(
                s,
                kind=JobKind.GOAL,
                domain=domain,
                scene="pantry",
                status=JobStatus.FAILED if failed else JobStatus.SUCCEEDED,
                outcome=outcome,
                request={"goal": "(inside container1 cube1)", "method": "OFL", "budget_s": 60},
                result={
                    "outcome": outcome.value if outcome else None,
                    "message": "benchmark job",
                    "plan": [["grasp", "cube1"], ["put-in", "cube1", "container1"]],
                    "version": versions,
                    "checks": [],
                    "metrics": {"time_s": 1.0},
                },
                base_version=max(1, versions - 1),
                result_version=versions if outcome == JobOutcome.LEARNED else None,
                started_at=t0 + timedelta(seconds=i),
                finished_at=t0 + timedelta(seconds=i + 1),
            )
        s.commit()
    engine.dispose()
    return newest


def _cleanup(database_url: str, domain: str) -> None:
    from sqlalchemy import delete

    from domains_store.db import lifecycle, make_engine, make_sessionmaker
    from domains_store.db.models import Domain

    engine = make_engine(database_url)
    with make_sessionmaker(engine)() as s:
        lifecycle.delete_domain_jobs(s, domain)
        s.execute(delete(Domain).where(Domain.name == domain))  # versions cascade
        s.commit()
    engine.dispose()


def _time_page(client: Any, path: str, requests: int, warmup: int = 3) -> dict[str, Any]:
    first = 0.0
    for i in range(warmup):
        t = time.perf_counter()
        r = client.get(path)
        if i == 0:
            first = (time.perf_counter() - t) * 1000
        if r.status_code != 200:
            raise RuntimeError(f"{path}: {r.status_code} {r.text[:200]}")
    times = []
    size = 0
    for _ in range(requests):
        t = time.perf_counter()
        r = client.get(path)
        times.append((time.perf_counter() - t) * 1000)
        size = len(r.content)
    times.sort()
    return {
        "page": path,
        "first_ms": round(first, 1),
        "p50_ms": round(statistics.median(times), 1),
        "p90_ms": round(times[min(len(times) - 1, int(0.9 * len(times)))], 1),
        "max_ms": round(times[-1], 1),
        "kb": round(size / 1024, 1),
    }


def run_ui_benchmark(
    versions: int, jobs: int, requests: int, progress: Callable[[str], None] = lambda _: None
) -> dict[str, Any]:
    """Serve, store the history, time every page; see the module docstring. `progress` hears
    what is going on."""
    import httpx

    from metaskill.commands.bench_api import _free_port, seed_domain

    folder = Path(tempfile.mkdtemp(prefix="metaskill-bench-ui-"))
    data = folder / "data"
    database_url = os.environ.get("DATABASE_URL") or f"sqlite:///{data / 'metaskill.sqlite'}"
    port = _free_port()
    env = {**os.environ, "METASKILL_REDIS_PREFIX": f"bench-ui-{uuid.uuid4().hex[:8]}"}
    env.pop("METASKILL_API_TOKEN", None)
    proc = subprocess.Popen(
        [*SERVE, "--port", str(port), "--workers", "0", "--data-dir", str(data)],
        env=env,
        start_new_session=True,
        stdout=subprocess.DEVNULL,
    )
    base = f"http://127.0.0.1:{port}"
    domain = f"bench-ui-{uuid.uuid4().hex[:8]}"
    seeded = False
    try:
        with httpx.Client(base_url=base, timeout=30) as client:
            deadline = time.monotonic() + 60
            while True:
                try:
                    if client.get("/health").status_code == 200:
                        break
                except httpx.HTTPError:
                    pass
                if time.monotonic() > deadline or proc.poll() is not None:
                    raise RuntimeError("the server did not start")
                time.sleep(0.3)
            progress(f"storing {versions} versions and {jobs} jobs")
            seeded = True
            seed_domain(database_url, domain, versions)
            job = _seed_jobs(database_url, domain, jobs, versions)
            pages = [
                "/ui/",
                f"/ui/domains/{domain}",
                f"/ui/domains/{domain}?page={max(1, versions // 100)}",
                f"/ui/domains/{domain}?page={versions}",  # past the end: the oldest page
                f"/ui/domains/{domain}/diff",
                f"/ui/domains/{domain}/diff?from=1&to={versions}",
                f"/ui/jobs/{job}",
                f"/ui/jobs/{job}/outcome",
                "/ui/submit",
                "/ui/scenes/pantry",
                "/ui/bench",
                "/ui/static/ui.js",
            ]
            rows = []
            for path in pages:
                rows.append(_time_page(client, path, requests))
                progress(f"{path}: median {rows[-1]['p50_ms']} ms, max {rows[-1]['max_ms']} ms")
    finally:
        proc.send_signal(signal.SIGTERM)
        try:
            proc.wait(20)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
        if seeded and os.environ.get("DATABASE_URL"):
            _cleanup(database_url, domain)
    return {
        "versions": versions,
        "jobs": jobs,
        "requests": requests,
        "database": database_url.split(":", 1)[0],
        "load": os.getloadavg()[0],
        "pages": rows,
    }


def register(app: typer.Typer, bench_app: typer.Typer) -> None:
    del app

    @bench_app.command("ui")
    def bench_ui(
        versions: Annotated[int, typer.Option(help="Versions of the domain.", min=2)] = 1000,
        jobs: Annotated[int, typer.Option(help="Jobs on the domain.", min=1)] = 1000,
        requests: Annotated[int, typer.Option(help="Fetches per page.", min=1)] = 20,
        as_json: Annotated[bool, typer.Option("--json", help="Print JSON.")] = False,
    ) -> None:
        """Time the web UI's pages on a domain with a long history (ms per page)."""
        report = run_ui_benchmark(versions, jobs, requests, lambda line: typer.echo(line, err=True))
        if as_json:
            emit(report)
            return
        say(f"{versions} versions, {jobs} jobs, {report['database']}, load {report['load']:.1f}")
        say("| page | first ms | median ms | p90 ms | max ms | KiB |")
        say("| --- | --- | --- | --- | --- | --- |")
        for r in report["pages"]:
            times = f"{r['first_ms']} | {r['p50_ms']} | {r['p90_ms']} | {r['max_ms']}"
            say(f"| `{r['page']}` | {times} | {r['kb']} |")
