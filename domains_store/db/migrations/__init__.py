"""Alembic migrations of the metaskill schema (run with `domains_store.db.upgrade`)."""
