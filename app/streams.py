"""One reader for every open event stream: `GET /jobs/{id}/events` holds nothing while it waits.

A job's events are a Redis list (`domains_store.db.lifecycle`). Each open stream subscribes
here and waits on a queue of its own; one task reads every subscribed job's list in one Redis
round trip per tick (from the oldest event a subscriber of that job still needs, up to a page)
and hands each subscriber what it has not had. A stream holds no database connection and no
transaction, and no thread: a thousand streams on one job cost one read per tick, and the
status check that ends a stream whose job ended without an `end` event (Redis lost it) is one
query for all subscribed jobs every `status_every_s`.

Admission: at most `max_streams` streams at once (503 beyond) and `max_per_client` from one
client address (429 beyond), each with `Retry-After`.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import logging
from collections import Counter
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import anyio
from redis.asyncio import Redis as AsyncRedis
from redis.exceptions import RedisError

log = logging.getLogger(__name__)

#: events read per job and tick at most (a subscriber replaying history catches up page by page)
PAGE = 200


class StreamRefused(Exception):
    """No room for another stream: `status` is 429 (this client has its share) or 503 (the
    service has its maximum)."""

    def __init__(self, status: int, message: str) -> None:
        super().__init__(message)
        self.status = status
        self.message = message


@dataclass(eq=False)
class Subscriber:
    """One open stream: the job, the next event number it needs, its queue of
    (number, event), and the client it counts against."""

    job_id: str
    next: int
    client: str
    queue: asyncio.Queue[tuple[int, dict[str, Any]]] = field(
        default_factory=lambda: asyncio.Queue()
    )
    ended: bool = False


class StreamHub:
    """The subscriptions and the task that feeds them (started on the first subscription, in
    the event loop that serves the streams)."""

    def __init__(
        self,
        redis_url: str,
        key_of: Callable[[str], str],
        statuses: Callable[[Sequence[str]], dict[str, str | None]],
        terminal: frozenset[str],
        *,
        max_streams: int,
        max_per_client: int,
        tick_s: float = 0.2,
        status_every_s: float = 2.0,
    ) -> None:
        self.redis_url = redis_url
        self.key_of = key_of
        self.statuses = statuses
        self.terminal = terminal
        self.max_streams = max_streams
        self.max_per_client = max_per_client
        self.tick_s = tick_s
        self.status_every_s = status_every_s
        self._subs: dict[str, set[Subscriber]] = {}
        self._per_client: Counter[str] = Counter()
        self._count = 0
        self._task: asyncio.Task[None] | None = None
        self._redis: AsyncRedis | None = None
        self._wake = asyncio.Event()

    @property
    def open_streams(self) -> int:
        return self._count

    def admit(self, client: str) -> None:
        """Raise StreamRefused if no stream for `client` may open now."""
        if self._count >= self.max_streams:
            raise StreamRefused(
                503, f"the service has its maximum of {self.max_streams} open event streams"
            )
        if self._per_client[client] >= self.max_per_client:
            raise StreamRefused(
                429, f"this client has its maximum of {self.max_per_client} open event streams"
            )

    def subscribe(self, job_id: str, start: int, client: str) -> Subscriber:
        """A new stream of job `job_id`'s events from number `start` (StreamRefused if it
        may not open)."""
        self.admit(client)
        sub = Subscriber(job_id, start, client)
        self._subs.setdefault(job_id, set()).add(sub)
        self._per_client[client] += 1
        self._count += 1
        if self._task is None or self._task.done():
            self._task = asyncio.get_running_loop().create_task(self._run(), name="streams")
        self._wake.set()
        return sub

    def unsubscribe(self, sub: Subscriber) -> None:
        subs = self._subs.get(sub.job_id)
        if subs is None or sub not in subs:
            return
        subs.discard(sub)
        if not subs:
            del self._subs[sub.job_id]
        self._per_client[sub.client] -= 1
        if self._per_client[sub.client] <= 0:
            del self._per_client[sub.client]
        self._count -= 1

    async def aclose(self) -> None:
        """Stop the task and close the Redis connection (at shutdown)."""
        if self._task is not None:
            self._task.cancel()
            with contextlib.suppress(asyncio.CancelledError, Exception):
                await self._task
            self._task = None
        if self._redis is not None:
            await self._redis.aclose()
            self._redis = None

    async def _run(self) -> None:
        loop = asyncio.get_running_loop()
        last_status = loop.time()
        while self._subs:
            try:
                await self._read()
            except RedisError as exc:
                log.warning("event streams: Redis: %s", exc)
                await asyncio.sleep(1.0)
            except Exception:  # a stream must never take the feeder down
                log.exception("event streams: a round failed")
                await asyncio.sleep(1.0)
            now = loop.time()
            if now - last_status >= self.status_every_s and self._subs:
                last_status = now
                await self._end_finished()
            self._wake.clear()
            with contextlib.suppress(TimeoutError):
                await asyncio.wait_for(self._wake.wait(), self.tick_s)

    async def _read(self) -> None:
        """One round trip: each subscribed job's events from the oldest one a subscriber
        needs, handed to the subscribers that need them."""
        if self._redis is None:
            self._redis = AsyncRedis.from_url(self.redis_url)
        jobs = [(j, min(s.next for s in subs)) for j, subs in self._subs.items() if subs]
        if not jobs:
            return
        async with self._redis.pipeline(transaction=False) as pipe:
            for job_id, start in jobs:
                pipe.lrange(self.key_of(job_id), start, start + PAGE - 1)
            pages = await pipe.execute()
        for (job_id, start), raw in zip(jobs, pages, strict=True):
            if not raw:
                continue
            events = [json.loads(item) for item in raw]
            for sub in list(self._subs.get(job_id, ())):
                for k, event in enumerate(events):
                    seq = start + k
                    if seq < sub.next or sub.ended:
                        continue
                    sub.queue.put_nowait((seq, event))
                    sub.next = seq + 1
                    if event.get("type") == "end":
                        sub.ended = True

    async def _end_finished(self) -> None:
        """End the streams of jobs that finished without an `end` event (one query for all)."""
        ids = list(self._subs)
        try:
            found = await anyio.to_thread.run_sync(self.statuses, ids)
        except Exception as exc:  # the database is away: ask again next time
            log.warning("event streams: job statuses: %s", exc)
            return
        done = [j for j in ids if found.get(j) is None or found.get(j) in self.terminal]
        if not done or self._redis is None:
            return
        # a job that ended with its events still to be read is not ended here: they are
        try:
            async with self._redis.pipeline(transaction=False) as pipe:
                for job_id in done:
                    pipe.llen(self.key_of(job_id))
                lengths = await pipe.execute()
        except RedisError:
            return
        for job_id, length in zip(done, lengths, strict=True):
            for sub in list(self._subs.get(job_id, ())):
                if not sub.ended and sub.queue.empty() and sub.next >= int(length):
                    event = {"type": "end", "status": found.get(job_id)}
                    sub.queue.put_nowait((sub.next, event))
                    sub.ended = True
