"""`metaskill bench api`: API latency under concurrent load on loopback.

A server (`metaskill serve --workers 0`) runs in its own process over the configured database
and Redis (or SQLite and an embedded Redis); a domain with `versions` versions is stored first.
`clients` concurrent keep-alive connections then send `requests` requests per endpoint as
fast as the server answers (closed loop), and the latencies are reported as p50/p90/p99/max
with the throughput, and the CPU time each request cost the server process, the load generator
and, when they run on this machine, the PostgreSQL and Redis server processes (from /proc; any
other client of those servers is counted too). No worker consumes the queued jobs: the figures
are the API's own. The load generator shares the machine (and its cores) with the server; its
own garbage collector is paused while it measures (see `_measure`).
"""

from __future__ import annotations

import asyncio
import gc
import json
import logging
import os
import signal
import socket
import statistics
import subprocess
import sys
import tempfile
import time
import uuid
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path
from typing import Any

log = logging.getLogger(__name__)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def seed_domain(database_url: str, name: str, versions: int) -> None:
    """Store `versions` real versions (the pantry KB with one more learned position each)."""
    from domains_store.db import DomainVersion, make_engine, make_sessionmaker
    from domains_store.db.store import ensure_domain
    from domains_store.model import Position
    from domains_store.pddl_render import render_knowledge
    from domains_store.serialize import content_hash, kb_to_dict
    from scenarios.knowledge import initial_kb

    kb = initial_kb("pantry")
    assert kb is not None
    engine = make_engine(database_url)
    sessions = make_sessionmaker(engine)
    with sessions() as s:
        domain = ensure_domain(s, name, "pantry")
        rows = []
        for n in range(1, versions + 1):
            kb = replace(kb, positions=(*kb.positions, Position(f"p{n}", (n * 0.01, 0.0, 0.5))))
            rows.append(
                DomainVersion(
                    domain_id=domain.id,
                    number=n,
                    parent_number=n - 1 or None,
                    kb=kb_to_dict(kb),
                    pddl=render_knowledge(kb),
                    content_hash=content_hash(kb),
                    job_id=None,
                    changes={
                        "positions": {"added": [f"p{n}"], "removed": [], "changed": []},
                        "summary": [f"added position p{n}"],
                    },
                    message=f"benchmark version {n}",
                )
            )
        s.add_all(rows)
        domain.head_number = versions
        s.commit()
    engine.dispose()


#: the tables a run writes to (and deletes from again)
_WRITTEN = ("jobs", "demonstrations", "domain_versions", "domains")


def _cleanup(database_url: str, redis_url: str, prefix: str, name: str) -> None:
    """Delete the run's domain, jobs and Redis keys. On PostgreSQL the written tables are then
    vacuumed: with autovacuum off (as on the benchmark machine) each run would otherwise leave
    its ~5,000 deleted job rows, and their index entries, to slow the next runs down."""
    from redis import Redis
    from rq import Queue
    from sqlalchemy import delete, text

    from domains_store.db import Demonstration, Domain, Job, make_engine, make_sessionmaker

    engine = make_engine(database_url)
    with make_sessionmaker(engine)() as s:
        s.execute(delete(Demonstration).where(Demonstration.domain == name))
        s.execute(delete(Job).where(Job.domain == name))
        s.execute(delete(Domain).where(Domain.name == name))
        s.commit()
    if engine.dialect.name == "postgresql":
        with engine.connect().execution_options(isolation_level="AUTOCOMMIT") as conn:
            conn.execute(text(f"VACUUM (ANALYZE) {', '.join(_WRITTEN)}"))
    engine.dispose()
    r = Redis.from_url(redis_url)
    Queue(prefix, connection=r).empty()
    for key in r.scan_iter(f"{prefix}:*", count=1000):
        r.delete(key)
    r.close()


async def _request(
    reader: asyncio.StreamReader, writer: asyncio.StreamWriter, raw: bytes
) -> tuple[int, float]:
    t0 = time.perf_counter()
    writer.write(raw)
    head = await reader.readuntil(b"\r\n\r\n")
    status = int(head[9:12])
    length = 0
    for line in head.split(b"\r\n"):
        if line[:15].lower() == b"content-length:":
            length = int(line[15:])
    if length:
        await reader.readexactly(length)
    return status, time.perf_counter() - t0


async def _load(port: int, raw: bytes, clients: int, total: int) -> dict[str, Any]:
    latencies: list[float] = []
    statuses: dict[int, int] = {}
    remaining = total

    async def client() -> None:
        nonlocal remaining
        reader, writer = await asyncio.open_connection("127.0.0.1", port)
        try:
            while remaining > 0:
                remaining -= 1
                status, dt = await _request(reader, writer, raw)
                statuses[status] = statuses.get(status, 0) + 1
                latencies.append(dt)
        finally:
            writer.close()

    t0 = time.perf_counter()
    await asyncio.gather(*(client() for _ in range(clients)))
    wall = time.perf_counter() - t0
    latencies.sort()

    def q(p: float) -> float:
        return round(latencies[min(len(latencies) - 1, int(p * len(latencies)))] * 1000, 2)

    return {
        "requests": len(latencies),
        "p50_ms": q(0.50),
        "p90_ms": q(0.90),
        "p99_ms": q(0.99),
        "max_ms": round(latencies[-1] * 1000, 2),
        "mean_ms": round(statistics.fmean(latencies) * 1000, 2),
        "req_per_s": round(len(latencies) / wall, 1),
        "statuses": {str(k): v for k, v in sorted(statuses.items())},
    }


def _measure(port: int, raw: bytes, clients: int, total: int) -> dict[str, Any]:
    """`_load`, with this (load-generating) process's garbage collector paused: a full
    collection here (50-200 ms after seeding) would stall every client at once and be counted
    as server latency. A run allocates little that only the collector could free."""
    gc.collect()
    gc.freeze()
    gc.disable()
    try:
        return asyncio.run(_load(port, raw, clients, total))
    finally:
        gc.enable()
        gc.unfreeze()


#: the endpoints `run_api_benchmark` measures, in order
ENDPOINTS = ("post_goals", "get_versions", "get_domains")


async def _hold(port: int, path: str, n: int, ready: Any, done: Any) -> None:
    """Open `n` event streams of `path` and keep them open until `done` is set; report how many
    opened (status 200 and the first line) and the other statuses on `ready`."""
    opened = 0
    statuses: dict[int, int] = {}
    writers: list[asyncio.StreamWriter] = []

    async def one() -> None:
        nonlocal opened
        try:
            reader, writer = await asyncio.open_connection("127.0.0.1", port)
        except OSError:
            statuses[0] = statuses.get(0, 0) + 1
            return
        writers.append(writer)
        writer.write(f"GET {path} HTTP/1.1\r\nHost: 127.0.0.1\r\n\r\n".encode())
        head = await reader.readuntil(b"\r\n\r\n")
        status = int(head[9:12])
        statuses[status] = statuses.get(status, 0) + 1
        if status == 200:
            opened += 1

    for k in range(0, n, 200):  # in bursts, as browsers open tabs
        await asyncio.gather(*(one() for _ in range(min(200, n - k))))
    ready.send({"opened": opened, "statuses": {str(k): v for k, v in sorted(statuses.items())}})
    while not done.is_set():
        await asyncio.sleep(0.2)
    for w in writers:
        w.close()


def _stream_holder(port: int, path: str, n: int, ready: Any, done: Any) -> None:
    """Process entry point: `_hold` in a loop of its own (the streams' client)."""
    import resource

    soft, hard = resource.getrlimit(resource.RLIMIT_NOFILE)
    resource.setrlimit(resource.RLIMIT_NOFILE, (max(soft, min(hard, n + 256)), hard))
    asyncio.run(_hold(port, path, n, ready, done))


def _cpu_s(pid: int) -> float:
    """User plus system CPU seconds of process `pid` (0 if it is gone)."""
    try:
        with open(f"/proc/{pid}/stat", "rb") as f:
            fields = f.read().rsplit(b")", 1)[1].split()
    except OSError:
        return 0.0
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def _cpu_by_name(names: tuple[str, ...]) -> dict[str, float]:
    """CPU seconds of all processes whose command name is one of `names`, per name (Linux)."""
    totals = dict.fromkeys(names, 0.0)
    for entry in os.scandir("/proc"):
        if not entry.name.isdigit():
            continue
        try:
            with open(f"/proc/{entry.name}/comm") as f:
                comm = f.read().strip()
        except OSError:
            continue
        if comm in totals:
            totals[comm] += _cpu_s(int(entry.name))
    return totals


def _tree_cpu_s(pid: int) -> float:
    """CPU seconds of `pid` and its live children (uvicorn's worker processes)."""
    total = _cpu_s(pid)
    try:
        with open(f"/proc/{pid}/task/{pid}/children") as f:
            children = [int(c) for c in f.read().split()]
    except OSError:
        children = []
    return total + sum(_tree_cpu_s(c) for c in children)


def _cpu_report(before: dict[str, float], after: dict[str, float], n: int) -> dict[str, float]:
    """Microseconds of CPU per request, by process kind."""
    return {f"{k}_us": round((after[k] - before[k]) / n * 1e6, 1) for k in before}


def _measure_cpu(pid: int, port: int, raw: bytes, clients: int, total: int) -> dict[str, Any]:
    """`_measure`, with the CPU per request of the server (`pid`), PostgreSQL, Redis and the
    load generator (this process)."""
    names = ("postgres", "redis-server")
    before = {"server": _tree_cpu_s(pid), **_cpu_by_name(names), "client": time.process_time()}
    report = _measure(port, raw, clients, total)
    after = {"server": _tree_cpu_s(pid), **_cpu_by_name(names), "client": time.process_time()}
    report["cpu_per_request"] = _cpu_report(before, after, report["requests"])
    return report


def _http(method: str, path: str, body: dict[str, Any] | None = None) -> bytes:
    data = json.dumps(body).encode() if body is not None else b""
    head = f"{method} {path} HTTP/1.1\r\nHost: 127.0.0.1\r\n"
    if body is not None:
        head += f"Content-Type: application/json\r\nContent-Length: {len(data)}\r\n"
    return head.encode() + b"\r\n" + data


def run_api_benchmark(
    clients: int = 50,
    requests: int = 5000,
    versions: int = 1000,
    api_workers: int = 1,
    only: tuple[str, ...] = ENDPOINTS,
    on_stage: Callable[[str], None] | None = None,
    streams: int = 0,
) -> dict[str, Any]:
    """Start a server, seed its domain, and measure each endpoint of `only` (see ENDPOINTS).
    With `streams`, that many event streams of a queued job are opened first (from another
    process) and held open while the endpoints are measured. `on_stage(what)` is called as
    each stage starts (seeding, start-up, the streams, each warm-up and measurement)."""
    import httpx

    stage = on_stage or (lambda _what: None)
    unknown = set(only) - set(ENDPOINTS)
    if unknown:
        raise ValueError(f"unknown endpoints {sorted(unknown)}; choose from {ENDPOINTS}")

    from domains_store.db import upgrade
    from domains_store.settings import Settings
    from metaskill.embedded_redis import EmbeddedRedis

    settings = Settings()
    tmp = Path(tempfile.mkdtemp(prefix="metaskill-bench-"))
    embedded: EmbeddedRedis | None = None
    database_url = settings.database_url or f"sqlite:///{tmp / 'bench.sqlite'}"
    redis_url = settings.redis_url
    if not redis_url:
        embedded = EmbeddedRedis(tmp / "redis")
        redis_url = embedded.start()
    prefix = f"bench-{uuid.uuid4().hex[:8]}"
    name = prefix
    upgrade(database_url)
    t0 = time.perf_counter()
    stage(f"storing {versions} versions")
    seed_domain(database_url, name, versions)
    seed_s = time.perf_counter() - t0
    port = _free_port()
    env = dict(os.environ)
    env.update(
        {
            "DATABASE_URL": database_url,
            "REDIS_URL": redis_url,
            "METASKILL_REDIS_PREFIX": prefix,
            "METASKILL_DATA_DIR": str(tmp),
            # the streams all come from this machine's one address
            "METASKILL_MAX_STREAMS_PER_CLIENT": str(max(streams + 64, 256)),
            "METASKILL_MAX_STREAMS": str(max(streams + 64, 4096)),
        }
    )
    env.pop("METASKILL_API_TOKEN", None)
    stage("starting the server")
    server = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "metaskill",
            "serve",
            "--port",
            str(port),
            "--workers",
            "0",
            "--api-workers",
            str(api_workers),
        ],
        env=env,
        stdout=subprocess.DEVNULL,  # its start-up banner; our stdout is the report
        start_new_session=True,
    )
    try:
        deadline = time.monotonic() + 60
        while True:
            try:
                if httpx.get(f"http://127.0.0.1:{port}/health", timeout=2).status_code == 200:
                    break
            except httpx.HTTPError:
                pass
            if time.monotonic() > deadline or server.poll() is not None:
                raise RuntimeError("the benchmark server did not start")
            time.sleep(0.2)
        goal = _http(
            "POST",
            "/goals",
            {"domain": name, "scene": "pantry", "goal": "(inside container1 cube1)"},
        )
        versions_req = _http("GET", f"/domains/{name}/versions")
        domains_req = _http("GET", "/domains")
        holder = None
        done = None
        report: dict[str, Any] = {
            "clients": clients,
            "api_workers": api_workers,
            "database": database_url.split(":", 1)[0],
            "domain_versions": versions,
            "seed_s": round(seed_s, 2),
            "load_average": [round(x, 2) for x in os.getloadavg()],
        }
        if streams:
            import multiprocessing as mp

            stage(f"opening {streams} event streams")
            job = httpx.post(
                f"http://127.0.0.1:{port}/goals",
                json={"domain": name, "scene": "pantry", "goal": "(inside container1 cube1)"},
                timeout=30,
            ).json()
            ctx = mp.get_context("spawn")
            receive, send = ctx.Pipe(duplex=False)
            done = ctx.Event()
            holder = ctx.Process(
                target=_stream_holder,
                args=(port, f"/jobs/{job['job_id']}/events", streams, send, done),
                daemon=True,
            )
            holder.start()
            if not receive.poll(300):
                raise RuntimeError("the event streams did not open within 300 s")
            report["streams"] = {"asked": streams, **receive.recv()}
        for label, raw in (
            ("post_goals", goal),
            ("get_versions", versions_req),
            ("get_domains", domains_req),
        ):
            if label not in only:
                continue
            stage(f"warm-up {label}")
            asyncio.run(_load(port, raw, min(clients, 10), 200))
            stage(f"measuring {label}: {requests} requests")
            report[label] = _measure_cpu(server.pid, port, raw, clients, requests)
        if holder is not None and not holder.is_alive():
            report["streams"]["holder_died"] = True
        return report
    finally:
        if done is not None:
            done.set()
        if holder is not None:
            holder.join(10)
        server.send_signal(signal.SIGTERM)
        try:
            server.wait(20)
        except subprocess.TimeoutExpired:
            os.killpg(server.pid, signal.SIGKILL)
        try:
            _cleanup(database_url, redis_url, prefix, name)
        except Exception as exc:  # best effort: the figures are already measured
            log.warning("benchmark cleanup: %s", exc)
        if embedded is not None:
            embedded.stop()
