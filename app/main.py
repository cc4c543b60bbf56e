"""The FastAPI application: `create_app(settings)`; `app.main:app` builds it from the
environment (for `uvicorn app.main:app`)."""

from __future__ import annotations

import gc
import logging
import re
from collections.abc import AsyncIterator, Awaitable, Callable, MutableMapping
from contextlib import AbstractAsyncContextManager, asynccontextmanager
from typing import Any
from urllib.parse import quote

from fastapi import FastAPI, Request
from fastapi.exception_handlers import http_exception_handler
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse, RedirectResponse, Response
from fastapi_offline import FastAPIOffline
from redis.exceptions import RedisError
from sqlalchemy.exc import IntegrityError, InterfaceError, OperationalError
from starlette.exceptions import HTTPException as StarletteHTTPException

from app import docs_pages, openapi_security
from app.auth import PageForbidden, SignInRequired
from app.deps import PageAuthorized, ReadAuthorized
from app.errors import READ_TOKEN, errors
from app.fast_submit import HOT_PATHS, FastSubmit
from app.hotroute import HotPaths
from app.reconcile import Reconciler, WebhookSender
from app.routes import (
    domains,
    goals,
    health,
    jobs,
    scenarios,
    scene_bundles,
    snapshots,
    webhooks,
)
from app.security import BrowserGuard
from app.state import Services
from app.ui import pages as ui_pages
from domains_store.db.scene_store import sync_bundles
from domains_store.settings import Settings
from scenarios.catalog import register_scene_source

log = logging.getLogger(__name__)

READ_ERRORS = errors(READ_TOKEN)

Scope = MutableMapping[str, Any]
Message = MutableMapping[str, Any]
Receive = Callable[[], Awaitable[Message]]
Send = Callable[[Message], Awaitable[None]]
ASGIApp = Callable[[Scope, Receive, Send], Awaitable[None]]


class BodyLimit:
    """Reject request bodies above `limit` bytes with 413 before the app parses them."""

    def __init__(self, app: ASGIApp, limit: int, paths: dict[str, int] | None = None) -> None:
        self.app = app
        self.default = limit
        #: routes that take larger bodies (a scene bundle), by exact path
        self.paths = dict(paths or {})

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http" or scope["method"] in ("GET", "HEAD", "OPTIONS"):
            await self.app(scope, receive, send)
            return
        limit = self.paths.get(scope.get("path", ""), self.default)
        for name, value in scope.get("headers", []):
            if name == b"content-length":
                try:
                    too_big = int(value) > limit
                except ValueError:
                    await _reply(send, 400, "bad Content-Length")
                    return
                if too_big:
                    await _reply(send, 413, f"request body above {limit} bytes")
                    return
        chunks: list[bytes] = []
        size = 0
        while True:
            msg = await receive()
            if msg["type"] != "http.request":
                break
            body = msg.get("body", b"")
            size += len(body)
            if size > limit:
                await _reply(send, 413, f"request body above {limit} bytes")
                return
            chunks.append(body)
            if not msg.get("more_body", False):
                break
        data = b"".join(chunks)
        sent = False

        async def replay() -> Message:
            nonlocal sent
            if not sent:
                sent = True
                return {"type": "http.request", "body": data, "more_body": False}
            return await receive()

        await self.app(scope, replay, send)


async def _reply(send: Send, status: int, detail: str) -> None:
    import json

    body = json.dumps({"detail": detail}).encode()
    await send(
        {
            "type": "http.response.start",
            "status": status,
            "headers": [
                (b"content-type", b"application/json"),
                (b"content-length", b"%d" % len(body)),
            ],
        }
    )
    await send({"type": "http.response.body", "body": body})


API_DESCRIPTION = """A mobile manipulator that extends its own symbolic skill set.

Submit a goal (`POST /goals`) or a goal with a demonstration (`POST /demonstrations`) in a
scene (`GET /scenarios` lists the scenes and what goals may name in them). The 202 names a
job: follow it at `GET /jobs/{id}` or as Server-Sent Events at `GET /jobs/{id}/events`. A job
plans with the head version of its domain and explores if planning does not reach the goal;
what it learns becomes the domain's next version (`GET /domains/{name}/versions`).

A goal without `domain` goes to the scene's default domain (named like the scene, made on
first use); any other domain is made with `POST /domains`. Errors are `{"detail": ...}`
naming the culprit; each route lists those it returns. With METASKILL_API_TOKEN set, the
routes that change something need `Authorization: Bearer <token>` of a user of role write
(archiving, renaming and webhooks: admin); with METASKILL_READ_TOKEN or METASKILL_USERS_FILE
set, the routes that read jobs, domains or pictures need a user too. Each route's `security`
says what this service enforces."""


def _allowed_methods(openapi: dict[str, Any]) -> list[tuple[re.Pattern[str], str]]:
    """(path pattern, `Allow` value) for every path of the OpenAPI schema."""
    out = []
    for path, item in openapi.get("paths", {}).items():
        literal_parts = re.split(r"\{[^}]+\}", path)  # between the {parameters}
        pattern = re.compile("[^/]+".join(re.escape(part) for part in literal_parts))
        methods = sorted(m.upper() for m in item if m in ("get", "post", "put", "patch", "delete"))
        out.append((pattern, ", ".join(methods)))
    return out


#: the collector's thresholds in the API process (CPython's default is 700, 10, 10)
GC_THRESHOLDS = (20_000, 50, 100)


def create_app(settings: Settings | None = None, *, reconciler: bool = True) -> FastAPI:
    """The API over the database and Redis named by `settings` (default: the environment);
    with `reconciler`, its reconciler and webhook threads run while the app is served."""
    settings = settings or Settings()
    services = Services.create(settings)
    if settings.fast_submit:  # POST /goals and /demonstrations in group commits
        services.fast = FastSubmit.start(services)
    # Swagger UI and ReDoc from the fastapi-offline package's files: the docs pages load
    # nothing from outside (a lab network may have no internet)
    app = FastAPIOffline(
        redoc_url=None,  # `app.docs_pages`: ReDoc without its logo from the internet
        title="metaskill",
        version="0.1.0",
        description=API_DESCRIPTION,
        swagger_ui_parameters={"validatorUrl": None},  # no badge from validator.swagger.io
        lifespan=_lifespan(services, reconciler),
    )
    app.state.services = services
    # uploaded scenes: their bundles from the database, copied under the data folder
    register_scene_source(lambda: sync_bundles(services.sessions, settings.data_dir))
    _install_routes(app, services)
    _install_error_handlers(app)
    _install_middleware(app, settings)
    return app


def _lifespan(
    services: Services, reconciler: bool
) -> Callable[[FastAPI], AbstractAsyncContextManager[None]]:
    """The app's lifespan: the reconciler and the webhook sender (with `reconciler`) and the
    collector's settings while it is served; `services` closed after."""

    @asynccontextmanager
    async def lifespan(_app: FastAPI) -> AsyncIterator[None]:
        rec = Reconciler(services) if reconciler else None
        sender = WebhookSender(services) if reconciler else None
        if rec is not None and sender is not None:
            rec.start()
            sender.start()
        # What start-up loaded (modules, schemas, the ORM) lives as long as the process: moved
        # out of the collector's sight, a full collection scans only the objects made since,
        # and stops the event loop for a few ms instead of 50-100 ms under load.
        gc.collect()
        gc.freeze()
        # Long-lived objects made later (thousands of open event streams) would still be
        # scanned by a full collection every few seconds (70-100 ms pauses with 2,000 streams,
        # the p99 of every route): collections are made rarer, young ones larger.
        gc.set_threshold(*GC_THRESHOLDS)
        try:
            yield
        finally:
            await services.aclose()
            if rec is not None:
                rec.stop()
            if sender is not None:
                sender.stop()
            services.close()

    return lifespan


def _install_routes(app: FastAPI, services: Services) -> None:
    """The API's routers, the docs pages, the web UI and the schema's security."""
    docs_pages.install(app)
    for module in (goals, scenarios, scene_bundles, health, webhooks):
        app.include_router(module.router)
    # Reads are closed when a read token or a users file is set (`app.auth`); the schema says
    # per route what is enforced (`app.openapi_security`)
    closed = services.directory.reads_closed
    for module in (jobs, snapshots, domains):
        app.include_router(
            module.router,
            dependencies=[ReadAuthorized],
            responses=READ_ERRORS if closed else None,
        )
    ui_pages.install(app, [PageAuthorized])  # the web UI under /ui/ (`/` sends a browser there)
    openapi_security.install(app, services.directory)

    @app.get("/ui", include_in_schema=False)
    def _ui_slash() -> RedirectResponse:
        # relative: a redirect never names the host the request claimed
        return RedirectResponse("/ui/", status_code=307)


def _install_error_handlers(app: FastAPI) -> None:
    """How the app answers its exceptions: 405s with the schema's Allow, sign-in redirects and
    403 pages, 409 for integrity errors, 503 when the database or Redis is down, 400 or 422
    for invalid requests."""
    allowed: list[tuple[re.Pattern[str], str]] = []

    @app.exception_handler(StarletteHTTPException)
    async def _http_error(request: Request, exc: StarletteHTTPException) -> Response:
        if exc.status_code == 405:
            # Starlette's Allow names the methods of the first route on the path only; a path
            # served by several routes (GET and POST /domains) allows what the schema lists.
            if not allowed:
                allowed.extend(_allowed_methods(app.openapi()))
            for pattern, methods in allowed:
                if pattern.fullmatch(request.url.path):
                    exc.headers = {**(exc.headers or {}), "Allow": methods}
                    break
        return await http_exception_handler(request, exc)

    @app.exception_handler(SignInRequired)
    async def _sign_in(_request: Request, exc: SignInRequired) -> Response:
        return RedirectResponse(f"/ui/login?next={quote(exc.next_url, safe='/')}", status_code=303)

    @app.exception_handler(PageForbidden)
    async def _forbidden_page(request: Request, exc: PageForbidden) -> Response:
        return ui_pages.page(
            request, "error.html", 403, title="Not for your role", message=str(exc)
        )

    @app.exception_handler(IntegrityError)
    async def _conflict(_request: Request, exc: Exception) -> JSONResponse:
        log.warning("integrity error: %s", exc)
        return JSONResponse({"detail": "conflict with a concurrent change"}, status_code=409)

    @app.exception_handler(OperationalError)
    @app.exception_handler(InterfaceError)
    async def _db_down(_request: Request, exc: Exception) -> JSONResponse:
        log.error("database error: %s", exc)
        return JSONResponse({"detail": "the database is unavailable"}, status_code=503)

    @app.exception_handler(RedisError)
    async def _redis_down(_request: Request, exc: Exception) -> JSONResponse:
        log.error("redis error: %s", exc)
        return JSONResponse({"detail": "Redis is unavailable"}, status_code=503)

    @app.exception_handler(RequestValidationError)
    async def _invalid(_request: Request, exc: RequestValidationError) -> JSONResponse:
        errors = exc.errors()
        if any(e.get("type") == "json_invalid" for e in errors):
            return JSONResponse({"detail": "request body is not valid JSON"}, status_code=400)
        safe = [
            {"loc": list(e.get("loc", ())), "msg": str(e.get("msg", "")), "type": e.get("type")}
            for e in errors
        ]
        return JSONResponse({"detail": safe}, status_code=422)


def _install_middleware(app: FastAPI, settings: Settings) -> None:
    """From the outside in: the host check, the body limit and, with METASKILL_FAST_SUBMIT,
    the hot paths (inside the body limit)."""
    if settings.fast_submit:
        app.add_middleware(HotPaths, paths=HOT_PATHS)
    app.add_middleware(
        BodyLimit,
        limit=settings.max_body_bytes,
        paths={"/scenes": settings.max_bundle_mb * 2**20},
    )
    app.add_middleware(BrowserGuard, allowed_hosts=settings.allowed_host_names())


def __getattr__(name: str) -> Any:
    if name == "app":  # `uvicorn app.main:app`: built on first use from the environment
        return create_app()
    raise AttributeError(name)
