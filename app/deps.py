"""Typed dependencies: the services, a database session, the bearer-token check."""

from __future__ import annotations

import hmac
from collections.abc import AsyncIterator
from typing import Annotated, Any

from fastapi import Depends, HTTPException, Request
from fastapi.security import HTTPAuthorizationCredentials, HTTPBearer
from sqlalchemy.orm import Session

from app.state import Services


async def get_services(request: Request) -> Services:
    services: Services = request.app.state.services
    return services


ServicesDep = Annotated[Services, Depends(get_services)]


async def get_session(services: ServicesDep) -> AsyncIterator[Session]:
    """A session per request. Async so that FastAPI does not hop to a thread to create it; it
    opens no connection until the (threaded) route uses it."""
    session = services.sessions()
    try:
        yield session
    finally:
        session.close()


SessionDep = Annotated[Session, Depends(get_session)]

_bearer = HTTPBearer(auto_error=False, description="METASKILL_API_TOKEN, when it is set.")


def _check_bearer(services: Services, authorization: str | None) -> None:
    """401 unless `authorization` is `Bearer <token>` when a token is configured."""
    expected = services.settings.token()
    if expected is None:
        return
    scheme, _, given = (authorization or "").partition(" ")
    given = given.strip()
    if (
        not given
        or scheme.lower() != "bearer"
        or not hmac.compare_digest(given.encode(), expected.encode())
    ):
        raise HTTPException(
            status_code=401,
            detail="missing or wrong bearer token",
            headers={"WWW-Authenticate": "Bearer"},
        )


async def require_token(
    services: ServicesDep,
    credentials: Annotated[HTTPAuthorizationCredentials | None, Depends(_bearer)],
) -> None:
    """Mutating routes need `Authorization: Bearer <token>` when a token is configured."""
    header = f"{credentials.scheme} {credentials.credentials}" if credentials else None
    _check_bearer(services, header)


Authorized = Depends(require_token)


async def require_token_fast(request: Request) -> None:
    """`require_token` for the hot routes: one dependency instead of three (FastAPI's
    dependency solving is a good part of a request's cost). The same check, the same 401."""
    _check_bearer(request.app.state.services, request.headers.get("authorization"))


#: for routes with `FastAuthorized`: what `Authorized` puts in their OpenAPI operation
BEARER_SECURITY: dict[str, Any] = {"security": [{"HTTPBearer": []}]}
FastAuthorized = Depends(require_token_fast)
