"""The service's settings, from the environment (one class, pydantic-settings); read by the API,
the workers and the CLI alike."""

from __future__ import annotations

from pathlib import Path

from pydantic import AliasChoices, Field, SecretStr
from pydantic_settings import BaseSettings, SettingsConfigDict

from domains_store.defaults import DEFAULT_PLANNER, MAX_BUDGET_S, SOUNDNESS_PLANNERS


class Settings(BaseSettings):
    """Where the database and Redis are, the API token, and the job-handling knobs.

    With neither DATABASE_URL nor REDIS_URL the embedded default applies: SQLite in
    `data_dir` and a Redis that `metaskill serve` starts itself.
    """

    model_config = SettingsConfigDict(extra="ignore", populate_by_name=True)

    database_url: str | None = Field(default=None, validation_alias=AliasChoices("DATABASE_URL"))
    redis_url: str | None = Field(default=None, validation_alias=AliasChoices("REDIS_URL"))
    api_token: SecretStr | None = Field(
        default=None, validation_alias=AliasChoices("METASKILL_API_TOKEN")
    )
    #: with it set, reads (jobs, domains, pictures, the web UI) need it (or the API token)
    read_token: SecretStr | None = Field(
        default=None, validation_alias=AliasChoices("METASKILL_READ_TOKEN")
    )
    #: a TOML file of named users with roles (read, write, admin) and their tokens' SHA-256
    #: (`metaskill users add`); with it set, reads need a user too
    users_file: Path | None = Field(default=None, validation_alias="METASKILL_USERS_FILE")
    #: signs the UI's session cookies; unset: one made once in the data folder (secret.key)
    secret_key: SecretStr | None = Field(default=None, validation_alias="METASKILL_SECRET_KEY")
    #: how long a UI sign-in lasts
    session_hours: float = Field(
        default=12.0, gt=0, le=24 * 90, validation_alias="METASKILL_SESSION_HOURS"
    )
    #: `serve` on a non-loopback address without an API token refuses to start unless this is
    #: set on purpose
    allow_anonymous: bool = Field(default=False, validation_alias="METASKILL_ALLOW_ANONYMOUS")
    data_dir: Path = Field(
        default=Path("data"), validation_alias=AliasChoices("METASKILL_DATA_DIR")
    )
    #: prefix of our Redis keys and name of the RQ queue (tests use a unique one)
    redis_prefix: str = Field(
        default="metaskill",
        pattern=r"^[a-z0-9_\-]{1,40}$",
        validation_alias="METASKILL_REDIS_PREFIX",
    )
    #: seconds added to a job's budget to get RQ's job_timeout
    job_margin_s: float = Field(default=120.0, validation_alias="METASKILL_JOB_MARGIN_S")
    #: how often a running job reports that it is alive
    heartbeat_s: float = Field(default=2.0, gt=0, validation_alias="METASKILL_HEARTBEAT_S")
    #: a running job silent for this long belongs to a dead worker
    lost_after_s: float = Field(default=10.0, gt=0, validation_alias="METASKILL_LOST_AFTER_S")
    #: how often the API's reconciler looks for lost and stuck jobs
    reconcile_interval_s: float = Field(default=2.0, gt=0, validation_alias="METASKILL_RECONCILE_S")
    #: runs per job: 1 means a job of a dead worker fails, 2 re-queues it once, ...
    max_attempts: int = Field(default=1, ge=1, le=5, validation_alias="METASKILL_MAX_ATTEMPTS")
    #: after a cancel, a job that has not stopped by itself is killed after this long
    cancel_grace_s: float = Field(default=5.0, ge=0, validation_alias="METASKILL_CANCEL_GRACE_S")
    #: on SIGTERM a worker lets its running job finish for this long, then stops its work
    #: horse (the job is re-queued while it has attempts left, else failed)
    shutdown_grace_s: float = Field(
        default=5.0, ge=0, validation_alias="METASKILL_SHUTDOWN_GRACE_S"
    )
    #: admission: beyond this many queued jobs, POST /goals and /demonstrations answer 429
    max_queued_jobs: int = Field(default=10000, ge=1, validation_alias="METASKILL_MAX_QUEUED_JOBS")
    #: jobs of one domain running at once; a worker that takes one more puts it back
    max_running_per_domain: int = Field(
        default=4, ge=1, validation_alias="METASKILL_MAX_RUNNING_PER_DOMAIN"
    )
    #: domains the service holds at most (POST /domains, and a scene's default domain)
    max_domains: int = Field(default=1000, ge=1, validation_alias="METASKILL_MAX_DOMAINS")
    #: memory (MB) the API's caches of immutable things (knowledge of versions, version pages,
    #: checked goals) may hold together; the least recently used go first beyond it
    cache_mb: int = Field(default=64, ge=1, le=65536, validation_alias="METASKILL_CACHE_MB")
    #: resident memory (MB) of a job's work horse and its children; above it the job fails
    job_memory_mb: int = Field(default=2048, ge=16, validation_alias="METASKILL_JOB_MEMORY_MB")
    max_budget_s: float = Field(
        default=MAX_BUDGET_S, gt=0, validation_alias="METASKILL_MAX_BUDGET_S"
    )
    max_body_bytes: int = Field(default=65536, gt=0, validation_alias="METASKILL_MAX_BODY_BYTES")
    #: the largest scene bundle `POST /scenes` takes (MB, packed)
    max_bundle_mb: int = Field(
        default=20, ge=1, le=1024, validation_alias="METASKILL_MAX_BUNDLE_MB"
    )
    planner: str = Field(default=DEFAULT_PLANNER, validation_alias="METASKILL_PLANNER")
    #: the other planners whose plans a new version must execute too before it is committed
    #: (comma-separated names of `metaskill planners`; empty: only the robot's own)
    soundness_planners: str = Field(
        default=",".join(SOUNDNESS_PLANNERS), validation_alias="METASKILL_SOUNDNESS_PLANNERS"
    )

    #: goals a `certify` job (after each new version) samples from the version's language;
    #: 0 turns certification off
    certify_samples: int = Field(
        default=12, ge=0, le=500, validation_alias="METASKILL_CERTIFY_SAMPLES"
    )
    #: seconds a certify job may take (its RQ timeout adds METASKILL_JOB_MARGIN_S)
    certify_budget_s: float = Field(
        default=600.0, gt=0, validation_alias="METASKILL_CERTIFY_BUDGET_S"
    )

    #: seconds a `practice` job (after a version adds or changes meta-actions) spends on each
    #: such action's sibling goals; 0 turns practice off
    practice_budget_s: float = Field(
        default=120.0, ge=0, le=3600, validation_alias="METASKILL_PRACTICE_BUDGET_S"
    )

    #: the host names requests may name (`Host`), comma-separated; empty: any. `metaskill
    #: serve` on a loopback address sets the loopback names (a page elsewhere that rebinds its
    #: own name to 127.0.0.1 then reaches nothing)
    allowed_hosts: str = Field(default="", validation_alias="METASKILL_ALLOWED_HOSTS")
    #: event streams (GET /jobs/{id}/events) open at once at most (503 beyond) and from one
    #: client address (429 beyond); an open stream holds no database connection
    max_streams: int = Field(default=4096, ge=1, validation_alias="METASKILL_MAX_STREAMS")
    max_streams_per_client: int = Field(
        default=256, ge=1, validation_alias="METASKILL_MAX_STREAMS_PER_CLIENT"
    )
    fast_submit: bool = Field(
        default=False,
        validation_alias="METASKILL_FAST_SUBMIT",
        description="POST /goals and /demonstrations through the throughput pieces "
        "(`app.fast_submit`): served before FastAPI's routing (`HotPaths`), concurrent "
        "requests sharing one commit and one Redis round trip on a batch thread (the group "
        "commit), RQ job hashes from a template (`JobTemplate`), Redis commands packed by "
        "hiredis (`HiredisPacker`). Off (the default): ordinary FastAPI routes that store and "
        "enqueue each request's job in the request (RQ's `enqueue_many`). The answers are "
        "the same; BENCHMARKS.md says what the pieces buy.",
    )

    def allowed_host_names(self) -> tuple[str, ...]:
        """`allowed_hosts` as names (lower case, blanks dropped); () allows any."""
        return tuple(h.strip().lower() for h in self.allowed_hosts.split(",") if h.strip())

    def soundness_planner_names(self) -> tuple[str, ...]:
        """`soundness_planners` as names, blanks dropped."""
        return tuple(n.strip() for n in self.soundness_planners.split(",") if n.strip())

    def resolved_database_url(self) -> str:
        """DATABASE_URL, or SQLite in the data folder."""
        if self.database_url:
            return self.database_url
        return f"sqlite:///{(self.data_dir / 'metaskill.sqlite').resolve()}"

    def resolved_redis_url(self) -> str:
        if not self.redis_url:
            raise RuntimeError("REDIS_URL is not set (metaskill serve starts an embedded Redis)")
        return self.redis_url

    @property
    def queue_name(self) -> str:
        return self.redis_prefix

    def token(self) -> str | None:
        """The API token, or None when unset or empty (then no route needs one)."""
        value = self.api_token.get_secret_value() if self.api_token else ""
        return value or None

    def read_token_value(self) -> str | None:
        """The read token, or None when unset or empty."""
        value = self.read_token.get_secret_value() if self.read_token else ""
        return value or None

    def auth_configured(self) -> bool:
        """Whether any route needs a user (a token or a users file is set)."""
        return bool(self.token() or self.read_token_value() or self.users_file)
