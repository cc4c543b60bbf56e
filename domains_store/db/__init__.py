"""Versioned persistence of knowledge bases: SQLAlchemy 2 models, the store, diffs, migrations,
the job state machine and the RQ queue of jobs.

Nothing here imports the workers or the app; both use it.
"""

from domains_store.db.engine import make_engine, make_sessionmaker, upgrade
from domains_store.db.models import Base, Demonstration, Domain, DomainVersion, Job, JobStatus

__all__ = [
    "Base",
    "Demonstration",
    "Domain",
    "DomainVersion",
    "Job",
    "JobStatus",
    "make_engine",
    "make_sessionmaker",
    "upgrade",
]
