"""Fixtures of the web UI's tests: the service fixtures (a database, Redis, the app, workers)
and a headless Chromium for the browser tests (Debian's, through Playwright; skipped, saying
why, where there is none)."""

from __future__ import annotations

import os
import shutil
from collections.abc import Iterator
from typing import Any

import pytest

from tests.app.conftest import (  # noqa: F401  (fixtures, found by name)
    client,
    database_url,
    env,
    redis_url,
    settings,
    workers,
)

#: Playwright's own browser download cannot reach its host here: Debian's chromium is used
CHROMIUM_ARGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
]


def chromium_path() -> tuple[str | None, str]:
    """The Chromium to drive, or None and why there is none."""
    wanted = os.environ.get("METASKILL_CHROMIUM")
    for cand in ([wanted] if wanted else []) + ["/usr/bin/chromium", "/usr/bin/chromium-browser"]:
        if cand and os.access(cand, os.X_OK):
            return cand, ""
    found = shutil.which("chromium") or shutil.which("chromium-browser")
    if found:
        return found, ""
    return None, "no Chromium (apt-get install chromium, or set METASKILL_CHROMIUM)"


@pytest.fixture(scope="session")
def browser() -> Iterator[Any]:
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        pytest.skip("Playwright for Python is not installed (pip install -e '.[dev]')")
    path, why = chromium_path()
    if path is None:
        pytest.skip(why)
    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=path, args=CHROMIUM_ARGS)
        yield b
        b.close()
