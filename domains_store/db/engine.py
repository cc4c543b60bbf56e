"""Engines, sessions and schema migrations for PostgreSQL and SQLite."""

from __future__ import annotations

import logging
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from sqlalchemy import Engine, create_engine, event
from sqlalchemy.orm import Session, sessionmaker

log = logging.getLogger(__name__)

MIGRATIONS = Path(__file__).resolve().parent / "migrations"


def is_sqlite(url: str) -> bool:
    return url.startswith("sqlite")


def make_engine(url: str, *, pool_size: int = 10) -> Engine:
    """An engine for `url`. SQLite gets WAL, foreign keys and a busy timeout so that several
    processes (API, workers) can share one file."""
    if is_sqlite(url):
        engine = create_engine(
            url,
            connect_args={"check_same_thread": False, "timeout": 30},
            pool_size=pool_size,
            max_overflow=20,
        )

        @event.listens_for(engine, "connect")
        def _pragmas(dbapi_conn: Any, _record: Any) -> None:
            cur = dbapi_conn.cursor()
            cur.execute("PRAGMA journal_mode=WAL")  # persistent; cheap once set
            cur.execute("PRAGMA synchronous=NORMAL")
            cur.execute("PRAGMA foreign_keys=ON")
            cur.execute("PRAGMA busy_timeout=30000")
            cur.close()

        return engine
    return create_engine(
        url, pool_size=pool_size, max_overflow=20, pool_pre_ping=True, pool_recycle=1800
    )


def make_sessionmaker(engine: Engine) -> sessionmaker[Session]:
    return sessionmaker(engine, expire_on_commit=False)


def alembic_config(url: str) -> Any:
    """An Alembic config that finds the migrations inside the installed package."""
    from alembic.config import Config

    cfg = Config()
    cfg.set_main_option("script_location", str(MIGRATIONS))
    cfg.set_main_option("sqlalchemy.url", url.replace("%", "%%"))
    return cfg


def upgrade(url: str, revision: str = "head") -> None:
    """Bring the schema at `url` to `revision` (idempotent). A SQLite file is made readable by
    its owner alone (what the robot knows, and who asked what, stays the lab's); SQLite gives
    its journal files the same permissions."""
    from alembic import command

    command.upgrade(alembic_config(url), revision)
    path = sqlite_path(url)
    if path is not None and path.exists():
        path.chmod(0o600)


def sqlite_path(url: str) -> Path | None:
    """The file of a SQLite `url` (None for another database, or SQLite in memory)."""
    if not is_sqlite(url):
        return None
    name = url.split("///", 1)[1] if "///" in url else ""
    if not name or name == ":memory:" or name.startswith("file::memory:"):
        return None
    return Path(name.split("?", 1)[0])


def downgrade(url: str, revision: str = "base") -> None:
    from alembic import command

    command.downgrade(alembic_config(url), revision)


def aware(dt: datetime | None) -> datetime | None:
    """`dt` with UTC attached when the database (SQLite) returned it naive."""
    if dt is None or dt.tzinfo is not None:
        return dt
    return dt.replace(tzinfo=UTC)
