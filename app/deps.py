"""Typed dependencies: the services, a database session, who may call a route."""

from __future__ import annotations

from collections.abc import AsyncIterator
from typing import Annotated

from fastapi import Depends, Request
from sqlalchemy.orm import Session

from app.auth import Require, Role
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

#: the check of the hot write routes (POST /goals, /demonstrations), also called by
#: `app.hotroute.HotPaths` before the routing
require_write = Require(Role.WRITE)

#: routes that change something: a user of role write (when users or tokens are set)
Authorized = Depends(require_write)
#: routes that remove or rename, and the webhooks (their secrets): role admin
AdminOnly = Depends(Require(Role.ADMIN))
#: routes that read: role read, when reads are closed (a read token or a users file)
ReadAuthorized = Depends(Require(Role.READ))
#: the web UI's pages: like ReadAuthorized, but a browser not signed in goes to /ui/login
PageAuthorized = Depends(Require(Role.READ, page=True))
