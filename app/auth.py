"""Who a request is and what it may do: users with roles, bearer tokens, the UI's session cookie.

- **Users** (`Directory`): METASKILL_API_TOKEN is the user `api` (admin), METASKILL_READ_TOKEN
  the user `reader` (read), and METASKILL_USERS_FILE (TOML, `metaskill users add`) names more,
  each with a role and the SHA-256 of its token. Roles are ordered: read < write < admin.
- **Bearer**: `Authorization: Bearer <token>` names the user whose token it is.
- **Session cookie**: `/ui/login` takes a token and sets `metaskill_session`, signed with the
  service's secret (itsdangerous), HttpOnly, SameSite=Strict, expiring. It holds the user's name,
  a fingerprint of the token it was made from (a changed or removed token ends the session) and
  a CSRF token that every write made with the cookie must repeat in `X-CSRF-Token`.
- **What is enforced**: with no token and no users, nothing (a local, single-user service).
  Otherwise a write needs a user of role write (some routes admin); a read needs a user of role
  read when reads are closed: a read token or a users file is set.
"""

from __future__ import annotations

import hmac
import logging
import os
import secrets
from dataclasses import dataclass
from typing import Any

from fastapi import HTTPException, Request
from itsdangerous import BadSignature, SignatureExpired, URLSafeTimedSerializer

from domains_store.settings import Settings
from domains_store.users import (
    Role,
    User,
    UsersFileError,
    load_users_file,
    token_hash,
)

log = logging.getLogger(__name__)

SESSION_COOKIE = "metaskill_session"
CSRF_HEADER = "x-csrf-token"
READS = ("GET", "HEAD", "OPTIONS")


#: who a request is when nothing is enforced (no token, no users)
ANONYMOUS = User("anonymous", Role.ADMIN, "")


class Directory:
    """The users a service knows and how a token or a session cookie names one of them."""

    def __init__(self, users: list[User], *, reads_closed: bool) -> None:
        names: set[str] = set()
        digests: set[str] = set()
        for u in users:
            if u.name in names:
                raise UsersFileError(f"two users named {u.name!r}")
            if u.token_sha256 in digests:
                raise UsersFileError(f"user {u.name!r} has another user's token")
            names.add(u.name)
            digests.add(u.token_sha256)
        self.users = {u.name: u for u in users}
        #: False: nothing is enforced (no token and no users)
        self.enforced = bool(users)
        self.reads_closed = reads_closed and self.enforced

    @classmethod
    def from_settings(cls, settings: Settings) -> Directory:
        users = []
        api, read = settings.token(), settings.read_token_value()
        if api:
            users.append(User("api", Role.ADMIN, token_hash(api)))
        if read:
            users.append(User("reader", Role.READ, token_hash(read)))
        if settings.users_file is not None:
            users.extend(load_users_file(settings.users_file))
        return cls(users, reads_closed=bool(read) or settings.users_file is not None)

    def needs(self, role: Role) -> bool:
        """Whether a request must name a user of at least `role`."""
        if not self.enforced:
            return False
        return role > Role.READ or self.reads_closed

    def by_token(self, token: str) -> User | None:
        """The user whose token this is (every user compared: the time says nothing)."""
        digest = token_hash(token).encode()
        found = None
        for u in self.users.values():
            if hmac.compare_digest(digest, u.token_sha256.encode()):
                found = u
        return found


@dataclass(frozen=True)
class Session:
    """A signed-in browser: the user and the CSRF token its writes must repeat."""

    user: User
    csrf: str


class Sessions:
    """Session cookies: made at sign-in, read back on every request (signed, expiring)."""

    def __init__(self, secret: str, max_age_s: int) -> None:
        self.max_age_s = max_age_s
        self._signer = URLSafeTimedSerializer(secret, salt="metaskill-session")

    def make(self, user: User) -> tuple[str, str]:
        """(cookie value, CSRF token) for a new session of `user`."""
        csrf = secrets.token_urlsafe(24)
        value = self._signer.dumps({"u": user.name, "f": user.fingerprint, "c": csrf})
        return value, csrf

    def read(self, value: str, directory: Directory) -> Session | None:
        """The session of a cookie value, or None if it is forged, expired, or its user's
        token is no longer the one it was made from."""
        try:
            data = self._signer.loads(value, max_age=self.max_age_s)
        except (BadSignature, SignatureExpired):
            return None
        if not isinstance(data, dict):
            return None
        user = directory.users.get(str(data.get("u")))
        if user is None or not hmac.compare_digest(str(data.get("f")), user.fingerprint):
            return None
        return Session(user, str(data.get("c", "")))


def service_secret(settings: Settings) -> str:
    """METASKILL_SECRET_KEY, or one made once and kept in the data folder (0600), so that
    sessions outlive a restart and every API process of a data folder agrees."""
    given = settings.secret_key.get_secret_value() if settings.secret_key else ""
    if given:
        return given
    path = settings.data_dir / "secret.key"
    try:
        return path.read_text(encoding="ascii").strip()
    except FileNotFoundError:
        pass
    settings.data_dir.mkdir(parents=True, exist_ok=True)
    key = secrets.token_urlsafe(32)
    try:
        fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    except FileExistsError:  # another process made it first: use theirs
        return path.read_text(encoding="ascii").strip()
    with os.fdopen(fd, "w", encoding="ascii") as f:
        f.write(key + "\n")
    return key


class SignInRequired(Exception):
    """A UI page asked for by a browser that is not signed in (answered by a redirect to
    /ui/login)."""

    def __init__(self, next_url: str) -> None:
        self.next_url = next_url


class PageForbidden(Exception):
    """A UI page the signed-in user's role does not open (answered by a 403 page)."""


def identify(request: Request) -> tuple[User | None, Session | None]:
    """Who the request is: the user of its bearer token (401 if the token is wrong), else of
    its session cookie, else nobody. A cookie's write without its CSRF token is a 403."""
    services: Any = request.app.state.services
    directory: Directory = services.directory
    header = request.headers.get("authorization")
    if header is not None:
        scheme, _, given = header.partition(" ")
        user = directory.by_token(given.strip()) if scheme.lower() == "bearer" else None
        if user is None or not given.strip():
            raise HTTPException(
                401, "missing or wrong bearer token", headers={"WWW-Authenticate": "Bearer"}
            )
        return user, None
    cookie = request.cookies.get(SESSION_COOKIE)
    if cookie:
        session = services.ui_sessions.read(cookie, directory)
        if session is not None:
            if request.method not in READS:
                given = request.headers.get(CSRF_HEADER, "")
                if not given or not hmac.compare_digest(given, session.csrf):
                    raise HTTPException(403, "missing or wrong CSRF token (X-CSRF-Token)")
            return session.user, session
    return None, None


class Require:
    """A route's dependency: the request must come from a user of at least `role` (when the
    service enforces it). The user is kept in `request.state.user` for who-did-what; `page`
    routes send a browser that is not signed in to /ui/login instead of a 401."""

    def __init__(self, role: Role, *, page: bool = False) -> None:
        self.role = role
        self.page = page

    async def __call__(self, request: Request) -> None:
        directory: Directory = request.app.state.services.directory
        if not directory.enforced:
            request.state.user = ANONYMOUS
            return
        if not directory.needs(self.role):
            # an open route: whoever the request says it is, if that holds (for who-did-what)
            request.state.user = current_session(request)[0]
            return
        user, _ = identify(request)
        request.state.user = user
        if user is None:
            if self.page:
                raise SignInRequired(_here(request))
            raise HTTPException(
                401,
                f"this needs a user of role {self.role} (a bearer token, or sign in at /ui/login)",
                headers={"WWW-Authenticate": "Bearer"},
            )
        if user.role < self.role:
            message = f"user {user.name!r} has role {user.role}; this needs {self.role}"
            if self.page:
                raise PageForbidden(message)
            raise HTTPException(403, message)


def _here(request: Request) -> str:
    query = request.url.query
    return request.url.path + (f"?{query}" if query else "")


def actor(request: Request) -> str | None:
    """The name of the user a request came from (None: nobody signed in)."""
    user: User | None = getattr(request.state, "user", None)
    return None if user is None else user.name


def current_session(request: Request) -> tuple[User | None, Session | None]:
    """`identify` for a page: never raises (a wrong token on a page is nobody)."""
    try:
        return identify(request)
    except HTTPException:
        return None, None


def safe_next(url: str | None) -> str:
    """Where to go after signing in: a path of the UI, never another site."""
    if url and url.startswith("/ui/") and not url.startswith("//") and "\\" not in url:
        return url
    return "/ui/"
