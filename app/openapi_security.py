"""The OpenAPI document's security, per route as it is enforced: what each route's `Require`
dependency asks for under this service's users and tokens."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from fastapi import FastAPI, params
from fastapi.routing import APIRoute, iter_route_contexts

from app.auth import CSRF_HEADER, SESSION_COOKIE, Directory, Require, Role

SCHEMES: dict[str, Any] = {
    "bearer": {
        "type": "http",
        "scheme": "bearer",
        "description": "A user's token: METASKILL_API_TOKEN (admin), METASKILL_READ_TOKEN "
        "(read), or one of METASKILL_USERS_FILE.",
    },
    "session": {
        "type": "apiKey",
        "in": "cookie",
        "name": SESSION_COOKIE,
        "description": "The web UI's sign-in (/ui/login); a write with it also needs the "
        f"session's CSRF token in `{CSRF_HEADER}`.",
    },
}


def required_role(dependencies: Sequence[params.Depends]) -> Role | None:
    """The highest role among `dependencies` that are `Require` (None: there is none)."""
    roles = [d.dependency.role for d in dependencies if isinstance(d.dependency, Require)]
    return max(roles) if roles else None


def secure(document: dict[str, Any], app: FastAPI, directory: Directory) -> dict[str, Any]:
    """`document` with each operation's `security`, role and 401/403 as enforced: a route
    whose role is needed lists the bearer and the session schemes, one whose role is not (no
    users, or reads while they are open) an empty list."""
    paths = document.get("paths", {})
    used = False
    # routers are included as contexts (FastAPI >= 0.16x): a context holds the full path and the
    # router's dependencies together with the route's
    for context in iter_route_contexts(app.routes):
        route = context.original_route
        if not isinstance(route, APIRoute) or not route.include_in_schema:
            continue
        role = required_role(getattr(context, "dependencies", route.dependencies))
        for method in context.methods or ():
            op = paths.get(context.path_format or route.path_format, {}).get(method.lower())
            if op is None:
                continue
            if role is None or not directory.needs(role):
                op["security"] = []
                op.get("responses", {}).pop("401", None)
                continue
            used = True
            op["security"] = [{"bearer": []}, {"session": []}]
            op["x-required-role"] = str(role)
            responses = op.setdefault("responses", {})
            error = _error_schema(responses)
            responses["401"] = {
                "description": f"No user named: this needs a user of role {role} (a bearer "
                "token, or the UI's session).",
                **error,
            }
            if role > Role.READ:
                text = f"The user's role is below {role}."
                old = responses.get("403", {}).get("description")
                responses["403"] = {
                    "description": f"{old} Or: {text}" if old else text,
                    **error,
                }
    if used:
        document.setdefault("components", {}).setdefault("securitySchemes", {}).update(SCHEMES)
    return document


def _error_schema(responses: dict[str, Any]) -> dict[str, Any]:
    for response in responses.values():
        if "content" in response and "application/json" in response["content"]:
            schema = response["content"]["application/json"].get("schema")
            if schema and "detail" in str(schema):
                return {"content": {"application/json": {"schema": schema}}}
    return {}


def install(app: FastAPI, directory: Directory) -> None:
    """Make `app.openapi()` return the document with `secure` applied (built once)."""
    build = app.openapi

    def openapi() -> dict[str, Any]:
        if app.openapi_schema is None:
            app.openapi_schema = secure(build(), app, directory)
        return app.openapi_schema

    app.openapi = openapi  # type: ignore[method-assign]
