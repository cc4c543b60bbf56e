"""`HotPaths`: an ASGI middleware that serves the common case of the hot write routes (POST
/goals and /demonstrations) before FastAPI's routing and exception layers are entered; every
other request, and every request of theirs it does not take, reaches the routes as before.
"""

from __future__ import annotations

import inspect
from collections.abc import Callable, Coroutine
from dataclasses import dataclass
from typing import Any

from pydantic import BaseModel, ValidationError
from starlette.exceptions import HTTPException
from starlette.requests import Request
from starlette.responses import Response

#: a hot path's endpoint: the validated body and the request in, the response out
HotEndpoint = Callable[[Any, Request], Coroutine[Any, Any, Response]]


@dataclass(frozen=True)
class HotPath:
    """A POST route that `HotPaths` serves: its body model, a check of the request (the token:
    raises to refuse) and its endpoint. The route itself stays declared, for the OpenAPI
    document and for every request `HotPaths` passes on."""

    model: type[BaseModel]
    check: Callable[[Request], Coroutine[Any, Any, None]]
    endpoint: HotEndpoint


class HotPaths:
    """ASGI middleware: the common case of the hot write routes (POST /goals and
    /demonstrations) goes straight to its endpoint, past FastAPI's exception, routing and
    request-handling layers (in-process, the app's part of a request is a quarter to a third of
    what it is through FastAPI 0.168's routing: BENCHMARKS.md, issue 17).

    A request is taken when it is a POST to one of `paths`, its content type is exactly
    `application/json`, its check passes and its body validates; everything else goes on to
    the app unchanged, its body replayed, so that every other answer (401, 400, 422, 405,
    ...) is the app's own. An exception from the endpoint is answered by the app's handler for
    it (by status code, then by class), as FastAPI's exception layer would; one with no
    handler propagates (a 500 from the outer error middleware). Mount it inside any
    middleware that must see these requests (the body limit)."""

    def __init__(self, app: Any, paths: dict[str, HotPath]) -> None:
        self.app = app
        self.paths = paths
        #: requests of `paths` served here, and passed on to the app (for tests, diagnostics)
        self.served = 0
        self.passed = 0

    async def __call__(self, scope: Any, receive: Any, send: Any) -> None:
        hot = self.paths.get(scope.get("path", "")) if scope["type"] == "http" else None
        if hot is None:
            await self.app(scope, receive, send)
            return
        request = Request(scope, receive)
        if scope["method"] != "POST" or request.headers.get("content-type") != "application/json":
            self.passed += 1
            await self.app(scope, receive, send)
            return
        data = await request.body()
        try:
            await hot.check(request)
            body = hot.model.model_validate_json(data)
        except (HTTPException, ValidationError):
            self.passed += 1
            await self.app(scope, _replay(data, receive), send)  # the app words the answer
            return
        self.served += 1
        try:
            response = await hot.endpoint(body, request)
        except Exception as exc:
            response = await _handled(request, exc)
        await response(scope, receive, send)


def _replay(data: bytes, receive: Any) -> Any:
    """A `receive` that gives the already read body `data` again, then defers to `receive`."""
    sent = False

    async def replay() -> dict[str, Any]:
        nonlocal sent
        if not sent:
            sent = True
            return {"type": "http.request", "body": data, "more_body": False}
        message: dict[str, Any] = await receive()
        return message

    return replay


async def _handled(request: Request, exc: Exception) -> Response:
    """The response of the app's exception handler for `exc`; `exc` again if it has none."""
    # As Starlette splits them: 500 and Exception belong to the outer error middleware.
    handlers: dict[Any, Any] = request.app.exception_handlers
    handler = None
    if isinstance(exc, HTTPException) and exc.status_code != 500:
        handler = handlers.get(exc.status_code)
    if handler is None:
        kinds = (t for t in type(exc).__mro__ if t is not Exception and t in handlers)
        handler = next((handlers[t] for t in kinds), None)
    if handler is None:
        raise exc
    response = handler(request, exc)
    if inspect.isawaitable(response):
        response = await response
    if not isinstance(response, Response):
        raise TypeError(f"the exception handler for {type(exc).__name__} returned no Response")
    return response
