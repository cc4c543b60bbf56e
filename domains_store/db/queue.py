"""The RQ queue of jobs, shared by the API, the workers and the CLI: the queue itself, the
worker's entry points by dotted name (whoever enqueues never imports the workers), and putting
jobs on it.

A job on the queue carries only its id (JSON arguments); everything else is in the database.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, NamedTuple, Protocol

from redis import Redis
from redis.typing import EncodableT, FieldT
from rq import Callback, Queue
from rq.serializers import JSONSerializer
from rq.utils import now, utcformat

from domains_store.db.lifecycle import publish_event
from domains_store.settings import Settings

#: The job entry point and RQ callbacks, by dotted name.
RUN_JOB = "workers.jobs.run_job"
ON_FAILURE = "workers.jobs.on_rq_failure"
ON_STOPPED = "workers.jobs.on_rq_stopped"
RENDER_SNAPSHOT = "workers.jobs.render_snapshot"

#: an RQ job hash, as written to Redis
JobHash = dict[FieldT, EncodableT]


def make_queue(settings: Settings, redis: Redis) -> Queue:
    """The service's queue (named by METASKILL_REDIS_PREFIX) on `redis`, JSON-serialized;
    a job without its own timeout gets the longest budget plus the margin."""
    return Queue(
        settings.queue_name,
        connection=redis,
        serializer=JSONSerializer,
        default_timeout=int(settings.max_budget_s + settings.job_margin_s),
    )


class JobSpec(NamedTuple):
    """A job to put on the queue: its row's id, the RQ id of this copy, its RQ timeout."""

    job_id: str
    rq_id: str
    timeout_s: float


def job_options() -> dict[str, Any]:
    """What every `run_job` RQ job is created with, besides its id, arguments and timeout."""
    return {
        "result_ttl": 3600,
        "failure_ttl": 7 * 24 * 3600,
        "on_failure": Callback(ON_FAILURE),
        "on_stopped": Callback(ON_STOPPED),
    }


class JobHashes(Protocol):
    """Prebuilt RQ job hashes for one queue (the API's `JobTemplate`)."""

    @property
    def queue(self) -> Queue: ...

    def mapping(self, job_id: str, timeout: int, at: str) -> JobHash: ...


def enqueue_jobs(
    queue: Queue,
    jobs: Sequence[JobSpec],
    event: tuple[str, dict[str, Any]] | None = None,
    template: JobHashes | None = None,
    *,
    front: bool = False,
) -> None:
    """Put each job on the queue under its RQ id (JSON arguments only), and append `event`
    (prefix, event) to its event list, all in one Redis round trip. With `template` (for
    `queue`), the RQ job hashes are written from it, else by RQ. With `front`, the jobs go
    ahead of those waiting, the first of `jobs` first."""
    pipe = queue.connection.pipeline(transaction=False)
    if template is None:
        options = job_options()
        data = [
            Queue.prepare_data(
                RUN_JOB,
                args=(j.job_id,),
                job_id=j.rq_id,
                timeout=int(j.timeout_s) + 1,
                at_front=front,
                **options,
            )
            # each job pushed to the front goes ahead of the one before it
            for j in (reversed(jobs) if front else jobs)
        ]
        queue.enqueue_many(data, pipeline=pipe)
    else:
        if template.queue is not queue:
            raise ValueError("the job template belongs to another queue")
        at = utcformat(now())
        pipe.sadd(Queue.redis_queues_keys, queue.key)
        for j in jobs:
            mapping = template.mapping(j.job_id, int(j.timeout_s) + 1, at)
            pipe.hset(queue.job_class.key_for(j.rq_id), mapping=mapping)
        if front:
            pipe.lpush(queue.key, *[j.rq_id for j in reversed(jobs)])
        else:
            pipe.rpush(queue.key, *[j.rq_id for j in jobs])
    if event is not None:
        prefix, payload = event
        for j in jobs:
            publish_event(pipe, prefix, j.job_id, payload)
    pipe.execute()


def enqueue_job(
    queue: Queue,
    job_id: str,
    rq_id: str,
    timeout_s: float,
    event: tuple[str, dict[str, Any]] | None = None,
    *,
    front: bool = False,
) -> None:
    """`enqueue_jobs` of one job."""
    enqueue_jobs(queue, [JobSpec(job_id, rq_id, timeout_s)], event, front=front)
