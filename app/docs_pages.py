"""The ReDoc page, served from the service alone: fastapi-offline's ReDoc bundle with its one
address off the service (the Redocly logo in the menu's footer) pointed at the service's icon."""

from __future__ import annotations

import functools
from pathlib import Path

import fastapi_offline
from fastapi import FastAPI, Request
from fastapi.openapi.docs import get_redoc_html
from fastapi.responses import HTMLResponse, Response

BUNDLE = Path(fastapi_offline.__file__).parent / "static" / "redoc.standalone.js"
#: what the bundle fetches from the internet, and what it gets instead
OFFSITE_LOGO = "https://cdn.redoc.ly/redoc/logo-mini.svg"
LOGO = "/ui/static/icon.svg"
JS_PATH = "/docs-assets/redoc.standalone.js"


@functools.cache
def redoc_bundle() -> bytes:
    """The ReDoc bundle with its logo from the service (read once)."""
    return BUNDLE.read_bytes().replace(OFFSITE_LOGO.encode(), LOGO.encode())


def install(app: FastAPI, path: str = "/redoc") -> None:
    """Serve ReDoc at `path` (the app must be made with `redoc_url=None`)."""

    @app.get(path, include_in_schema=False)
    async def redoc_page(request: Request) -> HTMLResponse:
        root = request.scope.get("root_path", "")
        return get_redoc_html(
            openapi_url=f"{root}{app.openapi_url}",
            title=f"{app.title} - ReDoc",
            redoc_js_url=f"{root}{JS_PATH}",
            redoc_favicon_url=f"{root}/static-offline-docs/favicon.png",
            with_google_fonts=False,
        )

    @app.get(JS_PATH, include_in_schema=False)
    async def redoc_js() -> Response:
        return Response(
            redoc_bundle(),
            media_type="text/javascript",
            headers={"Cache-Control": "public, max-age=86400"},
        )
