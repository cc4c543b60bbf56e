"""A FastAPI route class for the hot JSON-body write routes (POST /goals, /demonstrations).

FastAPI's general request handler (content negotiation, dependency solving, JSON decoding,
then validation) costs about 70 us per request more than the work itself. For an endpoint of
the form `async def f(body: Model, request: Request) -> Response` whose dependencies take only
the request, `HotJSONRoute` handles the common case itself: a request whose content type is
exactly `application/json` runs the dependencies, then parses and validates the body in one
pydantic call, then calls the endpoint. Everything else (another content type, a body that
does not parse or validate) goes to FastAPI's own handler, so every error response is exactly
FastAPI's. A route of any other shape always uses FastAPI's handler. The OpenAPI document is
unchanged: the route is a plain `APIRoute` as far as it is concerned.

`HotPaths`, an ASGI middleware, goes further for the same routes: it serves their common case
before FastAPI's routing and exception layers are entered; what it passes on reaches the
route (and `HotJSONRoute`) as before.
"""

from __future__ import annotations

import inspect
from collections.abc import Callable, Coroutine
from contextvars import ContextVar
from dataclasses import dataclass
from typing import Any

from fastapi.dependencies.models import Dependant
from fastapi.routing import APIRoute
from pydantic import BaseModel, ValidationError
from starlette.exceptions import HTTPException
from starlette.requests import Request
from starlette.responses import Response

_CONTEXT: ContextVar[Any] | None
try:  # how APIRoute.get_route_handler finds a route's effective (included) context
    from fastapi.routing import _effective_route_context_var as _CONTEXT
except ImportError:  # pragma: no cover - another FastAPI: only where it is not included
    _CONTEXT = None

Handler = Callable[[Request], Coroutine[Any, Any, Response]]


def _request_only(dep: Dependant) -> bool:
    """A dependency called with the request alone (no other parameters, no sub-dependencies,
    not a generator)."""
    return (
        dep.call is not None
        and inspect.iscoroutinefunction(dep.call)
        and dep.request_param_name is not None
        and not (
            dep.path_params
            or dep.query_params
            or dep.header_params
            or dep.cookie_params
            or dep.body_params
            or dep.dependencies
            or dep.websocket_param_name
            or dep.http_connection_param_name
            or dep.response_param_name
            or dep.background_tasks_param_name
            or dep.security_scopes_param_name
        )
    )


def _fast_parts(
    route: Any,
) -> tuple[type[BaseModel], str, str, list[Callable[..., Any]]] | None:
    """(body model, body parameter, request parameter, dependency calls) if the route has the
    shape the fast path handles, else None."""
    dep: Dependant = route.dependant
    if (
        dep.call is None
        or not inspect.iscoroutinefunction(dep.call)
        or dep.request_param_name is None
        or len(dep.body_params) != 1
        or getattr(route, "_embed_body_fields", True)
        or dep.path_params
        or dep.query_params
        or dep.header_params
        or dep.cookie_params
        or dep.websocket_param_name
        or dep.http_connection_param_name
        or dep.response_param_name
        or dep.background_tasks_param_name
        or dep.security_scopes_param_name
        or not all(_request_only(d) for d in dep.dependencies)
    ):
        return None
    field = dep.body_params[0]
    model = getattr(field.field_info, "annotation", None)
    if not (isinstance(model, type) and issubclass(model, BaseModel)):
        return None
    calls = [d.call for d in dep.dependencies if d.call is not None]
    return model, field.name, dep.request_param_name, calls


class HotJSONRoute(APIRoute):
    def get_route_handler(self) -> Handler:
        slow = super().get_route_handler()
        route: Any = self
        if _CONTEXT is not None:
            context = _CONTEXT.get()
            if context is not None and getattr(context, "original_route", None) is self:
                route = context  # included in a router: its dependencies too
        parts = _fast_parts(route)
        if parts is None:
            return slow
        model, body_name, request_name, calls = parts
        endpoint = route.dependant.call

        async def handler(request: Request) -> Response:
            if request.headers.get("content-type") != "application/json":
                return await slow(request)
            for call in calls:  # e.g. the token check: its 401 comes before any 422
                await call(**{request_name: request})
            try:
                body = model.model_validate_json(await request.body())
            except ValidationError:
                return await slow(request)  # FastAPI words the 400/422 (the body is cached)
            response = await endpoint(**{body_name: body, request_name: request})
            if not isinstance(response, Response):
                raise TypeError(f"{self.path}: a HotJSONRoute endpoint must return a Response")
            return response

        return handler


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
    request-handling layers (in-process, the app's part of a request went from 48 to 26 us).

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
