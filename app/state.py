"""The service's shared resources: engine, sessions, Redis, the RQ queue, a version cache."""

from __future__ import annotations

import contextlib
import logging
import sys
import threading
from collections import OrderedDict
from collections.abc import Callable, Sequence
from contextlib import AbstractContextManager
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, NamedTuple

from redis import Redis
from redis.connection import Encoder, PythonRespSerializer
from rq import Queue
from sqlalchemy import Connection, Engine, select
from sqlalchemy.orm import Session, sessionmaker

from app.auth import Directory, Sessions, service_secret
from app.batcher import Batcher
from app.streams import StreamHub
from domains_store.db import make_engine, make_sessionmaker
from domains_store.db.lifecycle import events_key, publish_event
from domains_store.db.models import TERMINAL, Domain, DomainVersion, Job
from domains_store.db.queue import BACKGROUND_KINDS, make_background_queue, make_queue
from domains_store.db.store import VersionNotFound, domains_stamp
from domains_store.model import KnowledgeBase
from domains_store.serialize import kb_from_dict
from domains_store.settings import Settings

if TYPE_CHECKING:
    from app.fast_submit import FastSubmit

try:
    import hiredis

    HIREDIS = True
except ImportError:  # pragma: no cover - a dependency; redis-py works without it
    HIREDIS = False

log = logging.getLogger(__name__)


class HiredisPacker:
    """redis-py's hiredis command packer without its per-argument Python encoding: hiredis
    encodes str (UTF-8), int, float and bytes itself, and a batch of jobs packs thousands of
    arguments. Anything hiredis refuses goes to redis-py's own packer (and its errors)."""

    def __init__(self) -> None:
        self._fallback = PythonRespSerializer(6000, Encoder("utf-8", "strict", False).encode)

    def pack(self, *args: Any) -> list[bytes]:
        command = args[0]
        if isinstance(command, str) and " " in command:  # e.g. "CLIENT SETNAME"
            args = (*command.split(), *args[1:])
        try:
            return [hiredis.pack_command(args)]
        except TypeError:
            packed: list[bytes] = self._fallback.pack(*args)
            return packed


def make_redis(url: str, *, hiredis_packer: bool = False) -> Redis:
    """A client of the Redis at `url`; with `hiredis_packer` (METASKILL_FAST_SUBMIT, when
    hiredis is installed) its commands are packed by `HiredisPacker`."""
    use = hiredis_packer and HIREDIS
    extra: dict[str, Any] = {"command_packer": HiredisPacker()} if use else {}
    return Redis.from_url(url, socket_timeout=5, socket_connect_timeout=5, **extra)


class LRU:
    """A thread-safe LRU map for immutable values, bounded in entries and in bytes: the
    least recently used go first while there are more than `size` entries or their weights
    (`weigh(value)`, bytes) sum to more than `max_bytes`. A value heavier than `max_bytes`
    alone is not kept."""

    def __init__(
        self,
        size: int = 1024,
        max_bytes: int | None = None,
        weigh: Callable[[Any], int] | None = None,
    ) -> None:
        self.size = size
        self.max_bytes = max_bytes
        self.weigh = weigh or deep_size
        self.bytes = 0
        self._data: OrderedDict[Any, tuple[Any, int]] = OrderedDict()
        self._lock = threading.Lock()

    def __len__(self) -> int:
        return len(self._data)

    def get(self, key: Any) -> Any:
        with self._lock:
            entry = self._data.get(key)
            if entry is None:
                return None
            self._data.move_to_end(key)
            return entry[0]

    def put(self, key: Any, value: Any) -> None:
        weight = self.weigh(value) if self.max_bytes is not None else 0
        with self._lock:
            old = self._data.pop(key, None)
            if old is not None:
                self.bytes -= old[1]
            if self.max_bytes is not None and weight > self.max_bytes:
                return
            self._data[key] = (value, weight)
            self.bytes += weight
            while len(self._data) > self.size or (
                self.max_bytes is not None and self.bytes > self.max_bytes
            ):
                _, (_, dropped) = self._data.popitem(last=False)
                self.bytes -= dropped


def deep_size(obj: Any) -> int:
    """About how many bytes `obj` and everything it holds take (`sys.getsizeof` summed over
    containers, dataclass fields and instance attributes; shared objects counted once)."""
    seen: set[int] = set()
    total = 0
    stack = [obj]
    while stack:
        o = stack.pop()
        if id(o) in seen or isinstance(o, type):
            continue
        seen.add(id(o))
        total += sys.getsizeof(o)
        if isinstance(o, str | bytes | bytearray | int | float | bool) or o is None:
            continue
        if isinstance(o, dict):
            stack.extend(o.keys())
            stack.extend(o.values())
        elif isinstance(o, list | tuple | set | frozenset):
            stack.extend(o)
        else:
            attrs = getattr(o, "__dict__", None)
            if attrs is not None:
                stack.append(attrs)
            for slot in getattr(type(o), "__slots__", ()):
                if hasattr(o, slot):
                    stack.append(getattr(o, slot))
    return total


class Head(NamedTuple):
    """What a domain's version pages depend on: its id, head number and creation time."""

    id: int
    head: int
    created_at: Any


def read_heads(services: Services, names: list[str]) -> list[Head | None]:
    """The heads of `names` (None for an unknown domain), in one query. Each read starts after
    its request arrived, so it sees every commit that had completed by then."""
    with services.engine.connect() as conn:
        rows = conn.execute(
            select(Domain.name, Domain.id, Domain.head_number, Domain.created_at).where(
                Domain.name.in_(sorted(set(names)))
            )
        ).all()
    found = {r[0]: Head(r[1], r[2], r[3]) for r in rows}
    return [found.get(n) for n in names]


def read_domain_stamps(services: Services, keys: list[None]) -> list[tuple[object, ...]]:
    """The domains' stamp (`domains_stamp`), once for every waiting reader."""
    with services.sessions() as session:
        stamp = domains_stamp(session)
    return [stamp] * len(keys)


def _read_failed(exc: BaseException) -> BaseException:
    from fastapi import HTTPException
    from sqlalchemy.exc import DBAPIError

    if isinstance(exc, DBAPIError):
        return HTTPException(503, "the database is unavailable")
    return HTTPException(500, f"could not read the domain ({type(exc).__name__})")


@dataclass
class Services:
    """What the API's requests share: the database, Redis and the queue, caches of immutable
    versions, and the batchers of reads (`fast`, the group commit of job creation, is started
    by `app.main.create_app` with METASKILL_FAST_SUBMIT)."""

    settings: Settings
    engine: Engine
    sessions: sessionmaker[Session]
    redis: Redis
    queue: Queue
    #: the queue of the service's own jobs (certify, practice), behind `queue`
    background_queue: Queue = field(init=False)
    #: every open event stream, fed by one reader (`app.streams`)
    streams: StreamHub = field(init=False)
    #: the caches share METASKILL_CACHE_MB: half for knowledge, 3/8 for pages, 1/8 for goals
    kb_cache: LRU = field(init=False)
    #: checked goals per (domain, head, variant, text): the normalised goal or its Invalid
    goal_cache: LRU = field(init=False)
    #: the versions pages' JSON bodies
    page_cache: LRU = field(init=False)
    #: SQLite has one writer at a time; queueing the API's writes on a lock avoids SQLite's
    #: sleep-and-retry busy handler (long tails). PostgreSQL writes run concurrently.
    write_lock: AbstractContextManager[Any] = field(default_factory=contextlib.nullcontext)
    sqlite: bool = False
    #: job creation in group commits (`app.fast_submit`); None: in each request
    fast: FastSubmit | None = None
    #: domain heads, one query for all concurrent readers
    heads: Batcher[str, Head | None] = field(init=False)
    #: the users and how a request names one (`app.auth`)
    directory: Directory = field(init=False)
    #: the web UI's signed session cookies
    ui_sessions: Sessions = field(init=False)

    def __post_init__(self) -> None:
        self.directory = Directory.from_settings(self.settings)
        max_age = int(self.settings.session_hours * 3600)
        self.ui_sessions = Sessions(service_secret(self.settings), max_age)
        if self.engine.dialect.name == "sqlite":
            self.write_lock = threading.Lock()
            self.sqlite = True
        self.background_queue = make_background_queue(self.settings, self.redis)
        prefix = self.settings.redis_prefix
        self.streams = StreamHub(
            self.settings.resolved_redis_url(),
            lambda job_id: events_key(prefix, job_id),
            self.job_statuses,
            frozenset(TERMINAL),
            max_streams=self.settings.max_streams,
            max_per_client=self.settings.max_streams_per_client,
        )
        self.heads = Batcher("heads", lambda names: read_heads(self, names), _read_failed)
        #: the domains list's stamp, one query for all concurrent readers
        self.domain_stamps: Batcher[None, tuple[object, ...]] = Batcher(
            "domain-stamps", lambda keys: read_domain_stamps(self, keys), _read_failed
        )
        budget = self.settings.cache_mb * 2**20
        self.kb_cache = LRU(256, budget // 2)
        self.goal_cache = LRU(4096, budget // 8)
        self.page_cache = LRU(4096, budget * 3 // 8, weigh=len)

    @staticmethod
    def create(settings: Settings) -> Services:
        engine = make_engine(settings.resolved_database_url())
        redis = make_redis(settings.resolved_redis_url(), hiredis_packer=settings.fast_submit)
        return Services(
            settings, engine, make_sessionmaker(engine), redis, make_queue(settings, redis)
        )

    def job_statuses(self, ids: Sequence[str]) -> dict[str, str | None]:
        """The status of each of the jobs `ids` (missing ones left out), in one short query."""
        with self.sessions() as session:
            rows = session.execute(select(Job.id, Job.status).where(Job.id.in_(list(ids)))).all()
        return {job_id: status for job_id, status in rows}

    def queue_of(self, kind: str) -> Queue:
        """The queue a job of `kind` waits on (the service's own kinds: the background one)."""
        return self.background_queue if kind in BACKGROUND_KINDS else self.queue

    def kb_at(
        self, session: Session | Connection, domain_id: int, name: str, number: int
    ) -> KnowledgeBase:
        """The knowledge base of version `number` (uncached; see `kb_cache`)."""
        data = session.scalar(
            select(DomainVersion.kb).where(
                DomainVersion.domain_id == domain_id, DomainVersion.number == number
            )
        )
        if data is None:
            raise VersionNotFound(f"domain {name!r} has no version {number}")
        return kb_from_dict(data)

    def publish(self, job_id: str, event: dict[str, Any]) -> None:
        publish_event(self.redis, self.settings.redis_prefix, job_id, event)

    async def aclose(self) -> None:
        """Answer what is pending in the batchers, then refuse new work; stop the streams."""
        if self.fast is not None:
            await self.fast.aclose()
        await self.heads.aclose()
        await self.domain_stamps.aclose()
        await self.streams.aclose()

    def close(self) -> None:
        """Stop the batchers' threads, then close the connections."""
        if self.fast is not None:
            self.fast.close()
        self.heads.shutdown()
        self.domain_stamps.shutdown()
        self.engine.dispose()
        self.redis.close()
