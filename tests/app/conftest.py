"""Service fixtures: a fresh database (PostgreSQL when DATABASE_URL is set, else SQLite), a
Redis (REDIS_URL, else an embedded one) with a unique key prefix and queue, the app, and real
`metaskill worker` processes."""

from __future__ import annotations

import contextlib
import os
import signal
import socket
import subprocess
import sys
import time
import uuid
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import psutil
import pytest
from fastapi.testclient import TestClient
from sqlalchemy import create_engine, text
from sqlalchemy.engine import make_url

from app.main import create_app
from domains_store.db import upgrade
from domains_store.settings import Settings
from metaskill.embedded_redis import EmbeddedRedis

REPO = Path(__file__).resolve().parents[2]


@contextlib.contextmanager
def fresh_database(folder: Path) -> Iterator[str]:
    """A new, migrated database: on the server of DATABASE_URL when set, else SQLite in
    `folder`; dropped afterwards."""
    base = os.environ.get("DATABASE_URL")
    if not base:
        url = f"sqlite:///{folder / 'metaskill.sqlite'}"
        upgrade(url)
        yield url
        return
    name = f"metaskill_t_{uuid.uuid4().hex[:10]}"
    admin = create_engine(base, isolation_level="AUTOCOMMIT")
    with admin.connect() as conn:
        conn.execute(text(f'CREATE DATABASE "{name}"'))
    url = make_url(base).set(database=name).render_as_string(hide_password=False)
    upgrade(url)
    yield url
    with admin.connect() as conn:
        conn.execute(text(f'DROP DATABASE IF EXISTS "{name}" WITH (FORCE)'))
    admin.dispose()


@pytest.fixture(scope="session")
def database_url(tmp_path_factory: pytest.TempPathFactory) -> Iterator[str]:
    with fresh_database(tmp_path_factory.mktemp("db")) as url:
        yield url


@pytest.fixture(scope="session")
def redis_url(tmp_path_factory: pytest.TempPathFactory) -> Iterator[str]:
    url = os.environ.get("REDIS_URL")
    if url:
        yield url
        return
    embedded = EmbeddedRedis(tmp_path_factory.mktemp("redis"))
    yield embedded.start()
    embedded.stop()


@pytest.fixture(scope="session")
def settings(
    database_url: str, redis_url: str, tmp_path_factory: pytest.TempPathFactory
) -> Settings:
    return Settings(
        database_url=database_url,
        redis_url=redis_url,
        data_dir=tmp_path_factory.mktemp("data"),
        redis_prefix=f"mst-{uuid.uuid4().hex[:10]}",
        heartbeat_s=0.3,
        lost_after_s=2.0,
        reconcile_interval_s=0.3,
        cancel_grace_s=1.0,
        job_margin_s=30.0,
    )


def settings_env(settings: Settings) -> dict[str, str]:
    env = dict(os.environ)
    env.update(
        {
            "DATABASE_URL": settings.resolved_database_url(),
            "REDIS_URL": settings.resolved_redis_url(),
            "METASKILL_DATA_DIR": str(settings.data_dir),
            "METASKILL_REDIS_PREFIX": settings.redis_prefix,
            "METASKILL_HEARTBEAT_S": str(settings.heartbeat_s),
            "METASKILL_LOST_AFTER_S": str(settings.lost_after_s),
            "METASKILL_RECONCILE_S": str(settings.reconcile_interval_s),
            "METASKILL_CANCEL_GRACE_S": str(settings.cancel_grace_s),
            "METASKILL_JOB_MARGIN_S": str(settings.job_margin_s),
            # the service's own jobs after each commit stay short in the tests
            "METASKILL_PRACTICE_BUDGET_S": "5",
            "METASKILL_CERTIFY_SAMPLES": "6",
            "PYTHONPATH": str(REPO),
        }
    )
    env.pop("METASKILL_API_TOKEN", None)
    return env


@pytest.fixture(scope="session")
def env(settings: Settings) -> dict[str, str]:
    return settings_env(settings)


@pytest.fixture(scope="session")
def client(settings: Settings) -> Iterator[TestClient]:
    app = create_app(settings)
    with TestClient(app) as c:
        yield c


class Workers:
    """Real `metaskill worker` processes, each in its own process group."""

    def __init__(self, env: dict[str, str]) -> None:
        self.env = env
        self.procs: list[subprocess.Popen[bytes]] = []

    def start(self) -> subprocess.Popen[bytes]:
        p = subprocess.Popen(
            [sys.executable, "-m", "metaskill", "worker"],
            env=self.env,
            cwd=REPO,
            start_new_session=True,
        )
        self.procs.append(p)
        return p

    def kill(self, p: subprocess.Popen[bytes]) -> None:
        """SIGKILL the worker and its work horse (RQ puts the horse in a session of its own,
        so it is found as a child, not through the process group)."""
        try:
            children = psutil.Process(p.pid).children(recursive=True)
        except psutil.NoSuchProcess:
            children = []
        with contextlib.suppress(ProcessLookupError):
            os.killpg(p.pid, signal.SIGKILL)
        for c in children:
            with contextlib.suppress(psutil.NoSuchProcess):
                c.kill()
        p.wait(10)

    def stop_all(self) -> None:
        for p in self.procs:
            if p.poll() is None:
                self.kill(p)
        self.procs.clear()


@pytest.fixture(scope="session")
def workers(env: dict[str, str]) -> Iterator[Workers]:
    w = Workers(env)
    w.start()
    yield w
    w.stop_all()


def wait_for(
    predicate: Callable[[], Any], timeout: float = 30.0, interval: float = 0.1, what: str = ""
) -> Any:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        value = predicate()
        if value:
            return value
        time.sleep(interval)
    raise AssertionError(f"timed out after {timeout} s waiting for {what or predicate}")


def wait_job(client: TestClient, job_id: str, timeout: float = 60.0) -> dict[str, Any]:
    def done() -> dict[str, Any] | None:
        body = client.get(f"/jobs/{job_id}").json()
        return body if body["status"] in ("succeeded", "failed", "cancelled") else None

    result: dict[str, Any] = wait_for(done, timeout, what=f"job {job_id}")
    return result


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def unique(prefix: str) -> str:
    return f"{prefix}-{uuid.uuid4().hex[:8]}"


def new_domain(services: Any, prefix: str, scene: str = "pantry") -> str:
    """A new domain for `scene` named `prefix-<random>`, made as POST /domains makes it (goals
    naming a domain that does not exist get a 404)."""
    from app.submissions import create_domain
    from scenarios.catalog import get_scene

    name = unique(prefix)
    create_domain(services, name, get_scene(scene))
    return name
