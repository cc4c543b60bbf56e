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
    _check(authorization, [expected])


def _check(authorization: str | None, accepted: list[str]) -> None:
    """401 unless `authorization` is `Bearer <one of accepted>`."""
    scheme, _, given = (authorization or "").partition(" ")
    given = given.strip()
    ok = False
    for token in accepted:  # every one compared: the time says nothing about which matched
        ok |= hmac.compare_digest(given.encode(), token.encode())
    if not given or scheme.lower() != "bearer" or not ok:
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

_read_bearer = HTTPBearer(
    auto_error=False,
    scheme_name="ReadBearer",
    description="METASKILL_READ_TOKEN (or METASKILL_API_TOKEN), when a read token is set.",
)


async def require_read(
    request: Request,
    credentials: Annotated[HTTPAuthorizationCredentials | None, Depends(_read_bearer)],
) -> None:
    """Reads need `Authorization: Bearer <read or API token>` when a read token is set."""
    accepted = request.app.state.services.settings.read_tokens()
    if accepted:
        header = f"{credentials.scheme} {credentials.credentials}" if credentials else None
        _check(header, accepted)


ReadAuthorized = Depends(require_read)


async def require_token_fast(request: Request) -> None:
    """`require_token` for the hot routes: one dependency instead of three (FastAPI's
    dependency solving is a good part of a request's cost). The same check, the same 401."""
    _check_bearer(request.app.state.services, request.headers.get("authorization"))


#: for routes with `FastAuthorized`: what `Authorized` puts in their OpenAPI operation
BEARER_SECURITY: dict[str, Any] = {"security": [{"HTTPBearer": []}]}
FastAuthorized = Depends(require_token_fast)
