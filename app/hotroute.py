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
"""

from __future__ import annotations

import inspect
from collections.abc import Callable, Coroutine
from contextvars import ContextVar
from typing import Any

from fastapi.dependencies.models import Dependant
from fastapi.routing import APIRoute
from pydantic import BaseModel, ValidationError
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
