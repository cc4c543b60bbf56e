"""The Alembic migrations build exactly the schema the models declare, and undo it."""

from __future__ import annotations

from pathlib import Path

from alembic.autogenerate import compare_metadata
from alembic.migration import MigrationContext
from sqlalchemy import create_engine, inspect

from domains_store.db.engine import downgrade, upgrade
from domains_store.db.models import Base


def test_the_migrations_make_the_models_schema(tmp_path: Path) -> None:
    url = f"sqlite:///{tmp_path / 'm.db'}"
    upgrade(url)
    engine = create_engine(url)
    with engine.connect() as conn:
        diff = compare_metadata(MigrationContext.configure(conn), Base.metadata)
    engine.dispose()
    # every table, column, index and foreign key of the models is made by a migration
    assert diff == [], diff


def test_the_migrations_go_down_and_up_again(tmp_path: Path) -> None:
    url = f"sqlite:///{tmp_path / 'm.db'}"
    upgrade(url)
    downgrade(url, "0004")
    engine = create_engine(url)
    columns = {c["name"] for c in inspect(engine).get_columns("jobs")}
    engine.dispose()
    assert "submitted_by" not in columns
    upgrade(url)
    engine = create_engine(url)
    columns = {c["name"] for c in inspect(engine).get_columns("jobs")}
    engine.dispose()
    assert {"submitted_by", "cancelled_by"} <= columns
