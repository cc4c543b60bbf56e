"""The service's shared resources: engine, sessions, Redis, the RQ queue, a version cache."""

from __future__ import annotations

import logging
import threading
from collections import OrderedDict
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


def make_queue(settings: Settings, redis: Redis) -> Queue:
    return Queue(
        settings.queue_name,
        connection=redis,
        serializer=JSONSerializer,
        default_timeout=int(settings.max_budget_s + settings.job_margin_s),
    )


def enqueue_job(queue: Queue, job_id: str, rq_id: str, timeout_s: float) -> None:
    """Put job `job_id` on the queue under RQ id `rq_id` (JSON arguments only)."""
    queue.enqueue(
        RUN_JOB,
        job_id,
        job_id=rq_id,
        job_timeout=int(timeout_s) + 1,
        result_ttl=3600,
        failure_ttl=7 * 24 * 3600,
        on_failure=Callback(ON_FAILURE),
        on_stopped=Callback(ON_STOPPED),
    )


@dataclass
class Services:
    settings: Settings
    engine: Engine
    sessions: sessionmaker[Session]
    redis: Redis
    queue: Queue
    _kb_cache: OrderedDict[tuple[int, int], KnowledgeBase] = field(default_factory=OrderedDict)
    _lock: threading.Lock = field(default_factory=threading.Lock)

    @staticmethod
    def create(settings: Settings) -> Services:
        engine = make_engine(settings.resolved_database_url())
        redis = Redis.from_url(
            settings.resolved_redis_url(), socket_timeout=5, socket_connect_timeout=5
        )
        return Services(
            settings, engine, make_sessionmaker(engine), redis, make_queue(settings, redis)
        )

    def head_kb(self, session: Session, domain: Domain) -> KnowledgeBase | None:
        """The head version's knowledge base (versions are immutable, so it is cached)."""
        if domain.head_number == 0:
            return None
        key = (domain.id, domain.head_number)
        with self._lock:
            kb = self._kb_cache.get(key)
            if kb is not None:
                self._kb_cache.move_to_end(key)
                return kb
        kb = load_kb(get_version(session, domain, domain.head_number))
        with self._lock:
            self._kb_cache[key] = kb
            while len(self._kb_cache) > 256:
                self._kb_cache.popitem(last=False)
        return kb

    def publish(self, job_id: str, event: dict[str, Any]) -> None:
        publish_event(self.redis, self.settings.redis_prefix, job_id, event)

    def close(self) -> None:
        self.engine.dispose()
        self.redis.close()
