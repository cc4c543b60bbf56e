"""The API's documentation pages (Swagger UI at /docs, ReDoc at /redoc) render in Chromium
from the service alone: any request to another host fails the test."""

from __future__ import annotations

import threading
from collections.abc import Iterator
from typing import Any

import pytest
import uvicorn

from app.main import create_app
from domains_store.settings import Settings
from tests.app.conftest import free_port, wait_for


@pytest.fixture(scope="module")
def base(settings: Settings) -> Iterator[str]:
    """The app served by uvicorn on a loopback port, in this process."""
    port = free_port()
    config = uvicorn.Config(
        create_app(settings, reconciler=False), host="127.0.0.1", port=port, log_level="warning"
    )
    server = uvicorn.Server(config)
    thread = threading.Thread(target=server.run, daemon=True)
    thread.start()
    wait_for(lambda: server.started, 30, 0.1, "uvicorn")
    try:
        yield f"http://127.0.0.1:{port}"
    finally:
        server.should_exit = True
        thread.join(10)


@pytest.mark.parametrize(
    ("path", "rendered"),
    [
        ("/docs", ".swagger-ui .opblock-tag"),  # the operations, grouped by tag
        ("/redoc", "[role=navigation] li, .menu-content li"),  # ReDoc's menu of operations
    ],
)
def test_the_docs_render_offline(base: str, browser: Any, path: str, rendered: str) -> None:
    page = browser.new_page()
    outside: list[str] = []
    failed: list[str] = []

    def seen(request: Any) -> None:
        if not request.url.startswith((base, "data:", "blob:", "about:")):
            outside.append(request.url)

    page.on("request", seen)
    page.on("requestfailed", lambda r: failed.append(r.url))
    # nothing off the service may load, so any such request is cut off (and recorded)
    page.route(
        "**/*",
        lambda route: route.continue_() if route.request.url.startswith(base) else route.abort(),
    )
    response = page.goto(base + path)
    assert response is not None and response.status == 200
    page.wait_for_selector(rendered, timeout=30_000)
    page.wait_for_load_state("networkidle")
    assert page.locator(rendered).count() >= 3
    assert not outside, outside
    assert not failed, failed
    page.close()
