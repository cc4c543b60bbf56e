"""The service's shared resources: engine, sessions, Redis, the RQ queue, a version cache."""

from __future__ import annotations

import contextlib
import logging
import threading
from collections import OrderedDict
from contextlib import AbstractContextManager
from dataclasses import dataclass, field
from typing import Any

from redis import Redis
from rq import Callback, Queue
from rq.serializers import JSONSerializer
from sqlalchemy import Engine
from sqlalchemy.orm import Session, sessionmaker

from app.settings import Settings
from domains_store.db import make_engine, make_sessionmaker
from domains_store.db.lifecycle import publish_event
from domains_store.db.models import Domain
from domains_store.db.store import get_version, load_kb
from domains_store.model import KnowledgeBase

log = logging.getLogger(__name__)

#: The job entry point and RQ callbacks, by dotted name (the API never imports the workers).
RUN_JOB = "workers.jobs.run_job"
ON_FAILURE = "workers.jobs.on_rq_failure"
ON_STOPPED = "workers.jobs.on_rq_stopped"
RENDER_SNAPSHOT = "workers.jobs.render_snapshot"


def make_queue(settings: Settings, redis: Redis) -> Queue:
    return Queue(
        settings.queue_name,
        connection=redis,
        serializer=JSONSerializer,
        default_timeout=int(settings.max_budget_s + settings.job_margin_s),
    )


def enqueue_job(
    queue: Queue,
    job_id: str,
    rq_id: str,
    timeout_s: float,
    event: tuple[str, dict[str, Any]] | None = None,
) -> None:
    """Put job `job_id` on the queue under RQ id `rq_id` (JSON arguments only), and append
    `event` (prefix, event) to its event list, all in one Redis round trip."""
    pipe = queue.connection.pipeline(transaction=False)
    queue.enqueue_call(
        RUN_JOB,
        args=(job_id,),
        job_id=rq_id,
        timeout=int(timeout_s) + 1,
        result_ttl=3600,
        failure_ttl=7 * 24 * 3600,
        on_failure=Callback(ON_FAILURE),
        on_stopped=Callback(ON_STOPPED),
        pipeline=pipe,
    )
    if event is not None:
        prefix, data = event
        publish_event(pipe, prefix, job_id, data)
    pipe.execute()


class LRU:
    """A small thread-safe LRU map for immutable values."""

    def __init__(self, size: int = 1024) -> None:
        self.size = size
        self._data: OrderedDict[Any, Any] = OrderedDict()
        self._lock = threading.Lock()

    def get(self, key: Any) -> Any:
        with self._lock:
            value = self._data.get(key)
            if value is not None:
                self._data.move_to_end(key)
            return value

    def put(self, key: Any, value: Any) -> None:
        with self._lock:
            self._data[key] = value
            self._data.move_to_end(key)
            while len(self._data) > self.size:
                self._data.popitem(last=False)


@dataclass
class Services:
    settings: Settings
    engine: Engine
    sessions: sessionmaker[Session]
    redis: Redis
    queue: Queue
    kb_cache: LRU = field(default_factory=lambda: LRU(256))
    page_cache: LRU = field(default_factory=lambda: LRU(4096))
    #: SQLite has one writer at a time; queueing the API's writes on a lock avoids SQLite's
    #: sleep-and-retry busy handler (long tails). PostgreSQL writes run concurrently.
    write_lock: AbstractContextManager[Any] = field(default_factory=contextlib.nullcontext)
    sqlite: bool = False

    @staticmethod
    def create(settings: Settings) -> Services:
        engine = make_engine(settings.resolved_database_url())
        redis = Redis.from_url(
            settings.resolved_redis_url(), socket_timeout=5, socket_connect_timeout=5
        )
        services = Services(
            settings, engine, make_sessionmaker(engine), redis, make_queue(settings, redis)
        )
        if engine.dialect.name == "sqlite":
            services.write_lock = threading.Lock()
            services.sqlite = True
        return services

    def head_kb(self, session: Session, domain: Domain) -> KnowledgeBase | None:
        """The head version's knowledge base (versions are immutable, so it is cached)."""
        if domain.head_number == 0:
            return None
        key = (domain.id, domain.head_number)
        kb: KnowledgeBase | None = self.kb_cache.get(key)
        if kb is None:
            kb = load_kb(get_version(session, domain, domain.head_number))
            self.kb_cache.put(key, kb)
        return kb

    def publish(self, job_id: str, event: dict[str, Any]) -> None:
        publish_event(self.redis, self.settings.redis_prefix, job_id, event)

    def close(self) -> None:
        self.engine.dispose()
        self.redis.close()
