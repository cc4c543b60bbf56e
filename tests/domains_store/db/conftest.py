"""Fixtures of the store's tests: a fresh, migrated database (the service fixtures' own)."""

from tests.app.conftest import database_url  # noqa: F401  (a fixture, found by name)
