"""The RQ queue of jobs, shared by the API, the workers and the CLI: the queue itself, the
worker's entry points by dotted name (whoever enqueues never imports the workers), and putting
jobs on it (`enqueue_jobs`: by RQ's `enqueue_many`, or for the API's request batches from a
`JobTemplate`).

A job on the queue carries only its id (JSON arguments); everything else is in the database.
"""

from __future__ import annotations

import threading
import zlib
from collections.abc import Sequence
from typing import Any, NamedTuple, cast

from redis import Redis
from redis.typing import EncodableT, FieldT
from rq import Callback, Queue
from rq.job import JobStatus as RQStatus
from rq.serializers import JSONSerializer
from rq.utils import now, utcformat

from domains_store.db.lifecycle import publish_event
from domains_store.outcomes import JobKind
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


#: Kinds of job the service gives itself (`domains_store.db.background`): they wait on a queue of
#: their own, behind the users' goals and demonstrations (a worker takes from the first of its
#: queues that has work).
BACKGROUND_KINDS = frozenset({JobKind.CERTIFY, JobKind.PRACTICE})


def make_background_queue(settings: Settings, redis: Redis) -> Queue:
    """The queue of the service's own jobs (`<prefix>-background`), as `make_queue`."""
    return Queue(
        f"{settings.queue_name}-background",
        connection=redis,
        serializer=JSONSerializer,
        default_timeout=int(settings.max_budget_s + settings.job_margin_s),
    )


def queue_for(kind: str, settings: Settings, redis: Redis) -> Queue:
    """The queue a job of `kind` waits on."""
    if kind in BACKGROUND_KINDS:
        return make_background_queue(settings, redis)
    return make_queue(settings, redis)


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


#: stands for the job id in a `JobTemplate` (a valid UUID that no job gets)
_PLACEHOLDER = "00000000-0000-4000-8000-000000000000"
#: RQ's job hash fields that hold the enqueue time
_TIMES = ("created_at", "enqueued_at")


class JobTemplate:
    """The Redis hash of a `run_job` RQ job as RQ itself builds it (`Queue.create_job`,
    `Job.to_dict`), made once per timeout for a placeholder id; `mapping` fills in a job's id
    (in its serialized arguments and its description) and enqueue time. Enqueuing a batch is
    then one HSET per job and one RPUSH for all, instead of an RQ `Job` object, two HSETs and an
    RPUSH per job (less than half the CPU per job: BENCHMARKS.md, issue 17); so the request
    batches enqueue, everything else goes through RQ's `enqueue_many`.
    The hash is RQ's private format, so pyproject.toml pins RQ's major version (written for RQ
    3.1); `tests/app/test_batch.py` checks the hash equals RQ's own and that RQ's `Job.fetch`
    reads both alike."""

    def __init__(self, queue: Queue) -> None:
        self.queue = queue
        self._by_timeout: dict[int, tuple[JobHash, bytes, bytes, str, str]] = {}
        self._lock = threading.Lock()

    def _parts(self, timeout: int) -> tuple[JobHash, bytes, bytes, str, str]:
        parts = self._by_timeout.get(timeout)
        if parts is not None:
            return parts
        job = self.queue.create_job(
            RUN_JOB,
            args=(_PLACEHOLDER,),
            job_id=_PLACEHOLDER,
            timeout=timeout,
            status=RQStatus.QUEUED,
            **job_options(),
        )
        job.origin = self.queue.name  # what Queue._prepare_for_queue sets at enqueue
        job.enqueued_at = now()
        mapping: JobHash = job.to_dict()
        data = zlib.decompress(cast(bytes, mapping.pop("data")))
        description = str(mapping.pop("description"))
        if (
            data.count(_PLACEHOLDER.encode()) != 1
            or description.count(_PLACEHOLDER) != 1
            or any(_PLACEHOLDER in str(v) for v in mapping.values())
        ):
            raise RuntimeError("RQ's job hash holds the job id where the template cannot fill it")
        data_head, data_tail = data.split(_PLACEHOLDER.encode())
        desc_head, desc_tail = description.split(_PLACEHOLDER)
        mapping["status"] = RQStatus.QUEUED.value
        parts = (mapping, data_head, data_tail, desc_head, desc_tail)
        with self._lock:
            self._by_timeout[timeout] = parts
        return parts

    def mapping(self, job_id: str, timeout: int, at: str) -> JobHash:
        """The hash of job `job_id` with RQ timeout `timeout`, enqueued at `at` (RQ's format)."""
        base, data_head, data_tail, desc_head, desc_tail = self._parts(timeout)
        out = dict(base)
        out["data"] = zlib.compress(data_head + job_id.encode() + data_tail)
        out["description"] = desc_head + job_id + desc_tail
        for name in _TIMES:
            out[name] = at
        return out


def enqueue_jobs(
    queue: Queue,
    jobs: Sequence[JobSpec],
    event: tuple[str, dict[str, Any]] | None = None,
    template: JobTemplate | None = None,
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
