"""The RQ worker of `metaskill worker`: a warm shutdown that ends within a grace period.

RQ's own warm shutdown (SIGTERM) waits for the running job however long it takes, and a second
signal kills the work horse without a word to our database. Here SIGTERM lets the job finish
for `grace_s`; then the work horse (its process group) is killed and the job is interrupted:
re-queued while it has attempts left, else failed (`workers.jobs.interrupted`). A second
SIGTERM does the same at once. The job's row is never left "running" for the reconciler.
"""

from __future__ import annotations

import contextlib
import logging
import os
import signal
import threading
import time
from datetime import timedelta
from types import FrameType
from typing import Any

from rq import Worker
from rq.utils import now

from domains_store.db.lifecycle import WORKER_ALIVE_S
from workers import jobs

log = logging.getLogger(__name__)


class GracefulWorker(Worker):
    """An RQ `Worker` whose warm shutdown waits at most `grace_s` for the running job."""

    def __init__(
        self, *args: Any, grace_s: float = 5.0, alive_key: str | None = None, **kwargs: Any
    ) -> None:
        kwargs.setdefault("work_horse_killed_handler", jobs.on_horse_killed)
        # Heartbeats every 5 s, idle (RQ's dequeue timeout is worker_ttl - 15) or busy, so
        # that `alive_key` tells the truth within WORKER_ALIVE_S.
        kwargs.setdefault("worker_ttl", 20)
        kwargs.setdefault("job_monitoring_interval", 5)
        super().__init__(*args, **kwargs)
        self.grace_s = grace_s
        self.alive_key = alive_key
        self._timer: threading.Timer | None = None
        self._job: Any = None
        #: set while no job is in hand (none running, or the last one marked)
        self._between_jobs = threading.Event()
        self._between_jobs.set()

    def execute_job(self, job: Any, queue: Any) -> None:
        self._job = job
        self._between_jobs.clear()
        try:
            super().execute_job(job, queue)
        finally:
            self._job = None
            self._between_jobs.set()

    def heartbeat(self, timeout: int | None = None, pipeline: Any = None) -> None:
        """RQ's heartbeat, and this worker's entry in `alive_key` (see /health)."""
        super().heartbeat(timeout, pipeline)
        if self.alive_key:
            conn = pipeline if pipeline is not None else self.connection
            conn.zadd(self.alive_key, {self.name: time.time() + WORKER_ALIVE_S})

    def register_death(self) -> None:
        with contextlib.suppress(Exception):  # Redis may be gone; the entry then expires
            if self.alive_key:
                self.connection.zrem(self.alive_key, self.name)
        super().register_death()

    def request_stop(self, signum: int, frame: FrameType | None) -> None:
        """Warm shutdown: no new job; the running one gets `grace_s` to finish."""
        if self.horse_pid and self._timer is None:
            log.warning("shutdown: the running job gets %.0f s to finish", self.grace_s)
            self._timer = threading.Timer(self.grace_s, self.stop_horse)
            self._timer.daemon = True
            self._timer.start()
        super().request_stop(signum, frame)

    def stop_horse(self) -> None:
        """Kill the work horse (RQ's monitor then calls `jobs.on_horse_killed`)."""
        pid = self.horse_pid
        if not pid:
            return
        jobs.SHUTTING_DOWN.set()
        log.warning("shutdown: stopping work horse %d", pid)
        with contextlib.suppress(ProcessLookupError, PermissionError):
            os.killpg(os.getpgid(pid), signal.SIGKILL)

    def request_force_stop(self, signum: int, frame: FrameType | None) -> None:
        """Cold shutdown (a second signal): stop the work horse now, mark its job, exit."""
        since = getattr(self, "_shutdown_requested_date", None)
        if since is not None and now() - since < timedelta(seconds=1):
            return  # the same signal delivered twice (RQ's own rule)
        job = self._job
        if self.horse_pid:
            self.stop_horse()
            self.wait_for_horse()
            if job is not None:
                jobs.on_horse_killed(job, None, None, None)
        raise SystemExit()

    def unsubscribe(self) -> None:
        """RQ's, without its unbounded wait: redis-py's pub/sub thread, once unsubscribed,
        waits up to a minute (RQ's `sleep_time`) for a subscription, and `stop()` joins it."""
        thread, pubsub = getattr(self, "pubsub_thread", None), self.pubsub
        if not thread or pubsub is None:
            return
        with contextlib.suppress(Exception):  # Redis may be gone: nothing to unsubscribe
            pubsub.unsubscribe()
        thread.stop(timeout=1.0)  # a daemon thread: it does not hold the exit
        with contextlib.suppress(Exception):
            pubsub.close()

    def stop_now(self, wait_s: float = 5.0) -> None:
        """Exit with no grace, from another thread (the process that started us is gone): the
        work horse is stopped, its job marked by the main thread (given `wait_s`), then the
        process ends, whatever the main thread is doing."""
        self.grace_s = 0.0
        self._stop_requested = True
        self.stop_horse()
        self._between_jobs.wait(wait_s)
        with contextlib.suppress(Exception):  # Redis may be gone too; the key has a TTL
            self.register_death()
        logging.shutdown()
        os._exit(0)
