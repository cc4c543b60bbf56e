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
from dataclasses import dataclass, replace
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
    from sqlalchemy import delete, text

    from domains_store.db import Domain, make_engine, make_sessionmaker

    _clear_jobs(database_url, redis_url, prefix, name)
    engine = make_engine(database_url)
    with make_sessionmaker(engine)() as s:
        s.execute(delete(Domain).where(Domain.name == name))
        s.commit()
    if engine.dialect.name == "postgresql":
        with engine.connect().execution_options(isolation_level="AUTOCOMMIT") as conn:
            conn.execute(text(f"VACUUM (ANALYZE) {', '.join(_WRITTEN)}"))
    engine.dispose()


def _clear_jobs(database_url: str, redis_url: str, prefix: str, name: str) -> None:
    """Delete the jobs of domain `name` (and their demonstrations) and the run's Redis keys:
    its queue is empty again."""
    from redis import Redis
    from rq import Queue
    from sqlalchemy import delete

    from domains_store.db import Demonstration, lifecycle, make_engine, make_sessionmaker

    engine = make_engine(database_url)
    with make_sessionmaker(engine)() as s:
        s.execute(delete(Demonstration).where(Demonstration.domain == name))
        lifecycle.delete_domain_jobs(s, name)
        s.commit()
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
    fast_submit: tuple[bool, ...] | None = None,
) -> dict[str, Any]:
    """Start a server, seed its domain, and measure each endpoint of `only` (see ENDPOINTS).
    With `streams`, that many event streams of a queued job are opened first (from another
    process) and held open while the endpoints are measured. `on_stage(what)` is called as
    each stage starts (seeding, start-up, the streams, each warm-up and measurement).

    `fast_submit` says with which METASKILL_FAST_SUBMIT the server runs: (False, True)
    measures each endpoint on a server without, then on one with it (the jobs of the first
    deleted in between), its figures under `<endpoint>` and `<endpoint>_fast`, and both side by
    side under `fast_vs_plain`. None: the environment's METASKILL_FAST_SUBMIT, where `both`
    means (False, True)."""
    unknown = set(only) - set(ENDPOINTS)
    if unknown:
        raise ValueError(f"unknown endpoints {sorted(unknown)}; choose from {ENDPOINTS}")
    modes = fast_submit if fast_submit is not None else _fast_submit_from_env()
    run = _Run.prepare(on_stage or (lambda _what: None))
    try:
        run.stage(f"storing {versions} versions")
        t0 = time.perf_counter()
        seed_domain(run.database_url, run.name, versions)
        report: dict[str, Any] = {
            "clients": clients,
            "api_workers": api_workers,
            "database": run.database_url.split(":", 1)[0],
            "domain_versions": versions,
            "seed_s": round(time.perf_counter() - t0, 2),
            "load_average": [round(x, 2) for x in os.getloadavg()],
        }
        for k, fast in enumerate(modes):
            if k:
                _clear_jobs(run.database_url, run.redis_url, run.prefix, run.name)
            suffix = "_fast" if fast and len(modes) > 1 else ""
            load = _Load(clients, requests, only, streams)
            measured = _serve_and_measure(run, fast, api_workers, load)
            report.update({f"{key}{suffix}": value for key, value in measured.items()})
        report["fast_submit"] = list(modes) if len(modes) > 1 else modes[0]
        if len(modes) > 1:
            report["fast_vs_plain"] = _side_by_side(report, only)
        return report
    finally:
        run.close()


def _fast_submit_from_env() -> tuple[bool, ...]:
    """The servers' METASKILL_FAST_SUBMIT as this process's environment says: `both` is
    (False, True), anything else what the settings make of it."""
    value = os.environ.get("METASKILL_FAST_SUBMIT", "")
    if value.strip().lower() == "both":
        return (False, True)
    from domains_store.settings import Settings

    return (Settings().fast_submit,)


@dataclass(frozen=True)
class _Load:
    """What each server of a run is measured with."""

    clients: int
    requests: int
    only: tuple[str, ...]
    streams: int


@dataclass
class _Run:
    """One benchmark run's database, Redis, key prefix and domain name; `close` deletes what
    the run wrote and stops the embedded Redis."""

    stage: Callable[[str], None]
    tmp: Path
    database_url: str
    redis_url: str
    prefix: str
    embedded: Any = None

    @property
    def name(self) -> str:
        return self.prefix

    @staticmethod
    def prepare(stage: Callable[[str], None]) -> _Run:
        """The configured database and Redis (else SQLite and an embedded Redis), migrated."""
        from domains_store.db import upgrade
        from metaskill.embedded_redis import EmbeddedRedis

        # DATABASE_URL and REDIS_URL as `Settings` reads them (it is not built here: the
        # environment's METASKILL_FAST_SUBMIT may be `both`, which only the bench knows)
        tmp = Path(tempfile.mkdtemp(prefix="metaskill-bench-"))
        database_url = os.environ.get("DATABASE_URL") or f"sqlite:///{tmp / 'bench.sqlite'}"
        embedded = None
        redis_url = os.environ.get("REDIS_URL")
        if not redis_url:
            embedded = EmbeddedRedis(tmp / "redis")
            redis_url = embedded.start()
        upgrade(database_url)
        prefix = f"bench-{uuid.uuid4().hex[:8]}"
        return _Run(stage, tmp, database_url, redis_url, prefix, embedded)

    def close(self) -> None:
        try:
            _cleanup(self.database_url, self.redis_url, self.prefix, self.name)
        except Exception as exc:  # best effort: the figures are already measured
            log.warning("benchmark cleanup: %s", exc)
        if self.embedded is not None:
            self.embedded.stop()


def _server_env(run: _Run, fast: bool, streams: int) -> dict[str, str]:
    """The environment of a benchmark server."""
    env = dict(os.environ)
    env.update(
        {
            "DATABASE_URL": run.database_url,
            "REDIS_URL": run.redis_url,
            "METASKILL_REDIS_PREFIX": run.prefix,
            "METASKILL_DATA_DIR": str(run.tmp),
            "METASKILL_FAST_SUBMIT": "1" if fast else "0",
            # the streams all come from this machine's one address
            "METASKILL_MAX_STREAMS_PER_CLIENT": str(max(streams + 64, 256)),
            "METASKILL_MAX_STREAMS": str(max(streams + 64, 4096)),
        }
    )
    env.pop("METASKILL_API_TOKEN", None)
    return env


def _start_server(run: _Run, fast: bool, api_workers: int, streams: int) -> tuple[Any, int]:
    """A `metaskill serve --workers 0` process and its port, once /health answers."""
    import httpx

    port = _free_port()
    command = ["serve", "--port", str(port), "--workers", "0", "--api-workers", str(api_workers)]
    server = subprocess.Popen(
        [sys.executable, "-m", "metaskill", *command],
        env=_server_env(run, fast, streams),
        stdout=subprocess.DEVNULL,  # its start-up banner; our stdout is the report
        start_new_session=True,
    )
    deadline = time.monotonic() + 60
    while True:
        try:
            if httpx.get(f"http://127.0.0.1:{port}/health", timeout=2).status_code == 200:
                return server, port
        except httpx.HTTPError:
            pass
        if time.monotonic() > deadline or server.poll() is not None:
            _stop_server(server)
            raise RuntimeError("the benchmark server did not start")
        time.sleep(0.2)


def _stop_server(server: Any) -> None:
    server.send_signal(signal.SIGTERM)
    try:
        server.wait(20)
    except subprocess.TimeoutExpired:
        os.killpg(server.pid, signal.SIGKILL)


def _serve_and_measure(run: _Run, fast: bool, api_workers: int, load: _Load) -> dict[str, Any]:
    """Start a server (METASKILL_FAST_SUBMIT `fast`), hold `load.streams` event streams open
    if asked, measure each endpoint of `load.only`, stop the server; the figures by endpoint
    (and `streams`)."""
    run.stage("starting the server" + (" (fast submit)" if fast else ""))
    server, port = _start_server(run, fast, api_workers, load.streams)
    holder = None
    done = None
    report: dict[str, Any] = {}
    body = {"domain": run.name, "scene": "pantry", "goal": "(inside container1 cube1)"}
    try:
        if load.streams:
            holder, done, report["streams"] = _open_streams(run, port, body, load.streams)
        for label, raw in (
            ("post_goals", _http("POST", "/goals", body)),
            ("get_versions", _http("GET", f"/domains/{run.name}/versions")),
            ("get_domains", _http("GET", "/domains")),
        ):
            if label not in load.only:
                continue
            run.stage(f"warm-up {label}")
            asyncio.run(_load(port, raw, min(load.clients, 10), 200))
            run.stage(f"measuring {label}: {load.requests} requests")
            report[label] = _measure_cpu(server.pid, port, raw, load.clients, load.requests)
        if holder is not None and not holder.is_alive():
            report["streams"]["holder_died"] = True
        return report
    finally:
        if done is not None:
            done.set()
        if holder is not None:
            holder.join(10)
        _stop_server(server)


def _open_streams(
    run: _Run, port: int, body: dict[str, Any], streams: int
) -> tuple[Any, Any, dict[str, Any]]:
    """Open `streams` event streams of a new queued job from another process; that process,
    the event that ends it, and what it opened."""
    import multiprocessing as mp

    import httpx

    run.stage(f"opening {streams} event streams")
    job = httpx.post(f"http://127.0.0.1:{port}/goals", json=body, timeout=30).json()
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
    return holder, done, {"asked": streams, **receive.recv()}


def _side_by_side(report: dict[str, Any], only: tuple[str, ...]) -> dict[str, str]:
    """Per endpoint, its figures without and with METASKILL_FAST_SUBMIT."""
    out = {}
    for label in only:
        plain, fast = report.get(label), report.get(f"{label}_fast")
        if plain is None or fast is None:
            continue
        out[label] = (
            f"p50 {plain['p50_ms']} / {fast['p50_ms']} ms, "
            f"p99 {plain['p99_ms']} / {fast['p99_ms']} ms, "
            f"{plain['req_per_s']} / {fast['req_per_s']} req/s, "
            f"server CPU {plain['cpu_per_request']['server_us']} / "
            f"{fast['cpu_per_request']['server_us']} us a request (plain / fast)"
        )
    return out
