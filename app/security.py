"""What a browser must not be able to make the service do, and what the service tells browsers.

`BrowserGuard` (one ASGI middleware, outermost):

- **Host** (DNS rebinding): with `allowed_hosts` (METASKILL_ALLOWED_HOSTS; `metaskill serve` on
  loopback sets the loopback names), a request whose `Host` is not among them gets 400. Empty:
  any host.
- **Cross-site writes**: a write (POST, PUT, PATCH, DELETE) that a page elsewhere could send
  without asking (an HTML form's content types: urlencoded, multipart, text/plain) gets 415; one
  whose `Origin` is not this service's own (`Host`, or an allowed host) gets 403. A write that
  carries a bearer token passes (no page elsewhere has it). Scripts with JSON and `curl` are
  unaffected.
- **HEAD**: answered as the GET of the same path, without the body.
- **Headers**: every response gets `X-Content-Type-Options: nosniff` and `Referrer-Policy:
  same-origin`; an HTML page also `Content-Security-Policy` (everything from the service itself,
  `frame-ancestors 'none'`) and `X-Frame-Options: DENY`.
"""

from __future__ import annotations

from collections.abc import Awaitable, Callable, MutableMapping
from typing import Any

Scope = MutableMapping[str, Any]
Message = MutableMapping[str, Any]
Receive = Callable[[], Awaitable[Message]]
Send = Callable[[Message], Awaitable[None]]
ASGIApp = Callable[[Scope, Receive, Send], Awaitable[None]]

#: the content types an HTML form (and so any page elsewhere) can send without a preflight
FORM_TYPES = (b"application/x-www-form-urlencoded", b"multipart/form-data", b"text/plain")
WRITES = ("POST", "PUT", "PATCH", "DELETE")
#: the UI's own forms (no script needed to sign in or out): form types pass, the Origin check
#: stays (and sign-out needs the session's CSRF token)
FORM_PATHS = frozenset({"/ui/login", "/ui/logout"})
#: our own pages: scripts and styles from the service (the docs pages set theirs up inline)
PAGE_POLICY = (
    "default-src 'self'; script-src 'self'; style-src 'self' 'unsafe-inline'; "
    "img-src 'self' data:; connect-src 'self'; frame-ancestors 'none'; base-uri 'self'; "
    "form-action 'self'"
)
DOCS_POLICY = (
    "default-src 'self'; script-src 'self' 'unsafe-inline'; style-src 'self' 'unsafe-inline'; "
    "img-src 'self' data:; connect-src 'self'; worker-src 'self' blob:; frame-ancestors 'none'; "
    "base-uri 'self'"
)


def _header(scope: Scope, name: bytes) -> bytes | None:
    for key, value in scope.get("headers", []):
        if key == name:
            return bytes(value)
    return None


def _host_name(host: bytes) -> str:
    """`example.org:8000` -> `example.org`; `[::1]:8000` -> `[::1]`."""
    text = host.decode("latin-1").strip().lower()
    if text.startswith("["):
        return text.split("]", 1)[0] + "]"
    return text.rsplit(":", 1)[0] if text.count(":") == 1 else text


async def _refuse(send: Send, status: int, detail: str) -> None:
    body = ('{"detail": "' + detail.replace('"', "'") + '"}').encode()
    await send(
        {
            "type": "http.response.start",
            "status": status,
            "headers": [
                (b"content-type", b"application/json"),
                (b"content-length", str(len(body)).encode()),
                (b"x-content-type-options", b"nosniff"),
            ],
        }
    )
    await send({"type": "http.response.body", "body": body})


class BrowserGuard:
    """See the module docstring."""

    def __init__(self, app: ASGIApp, allowed_hosts: tuple[str, ...] = ()) -> None:
        self.app = app
        self.allowed = frozenset(h.lower() for h in allowed_hosts if h and h != "*")

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        host = _host_name(_header(scope, b"host") or b"")
        if self.allowed and host not in self.allowed:
            await _refuse(send, 400, f"host {host!r} is not served here (METASKILL_ALLOWED_HOSTS)")
            return
        method = scope["method"]
        if method in WRITES and not self._bearer(scope):
            ctype = (_header(scope, b"content-type") or b"").split(b";")[0].strip().lower()
            if ctype in FORM_TYPES and scope.get("path") not in FORM_PATHS:
                await _refuse(send, 415, "send JSON (Content-Type: application/json)")
                return
            origin = _header(scope, b"origin")
            if origin is not None and not self._same_origin(origin, host):
                await _refuse(send, 403, "a write from another origin")
                return
        head = method == "HEAD"
        if head:
            scope = dict(scope, method="GET")
        done = [False]
        path = scope.get("path", "")
        docs = path in ("/docs", "/redoc") or path.startswith("/docs/")

        async def guarded(message: Message) -> None:
            if message["type"] == "http.response.start":
                headers = list(message.get("headers", []))
                names = {k.lower() for k, _ in headers}
                headers.append((b"x-content-type-options", b"nosniff"))
                headers.append((b"referrer-policy", b"same-origin"))
                ctype = next((v for k, v in headers if k.lower() == b"content-type"), b"")
                if ctype.startswith(b"text/html") and b"content-security-policy" not in names:
                    policy = DOCS_POLICY if docs else PAGE_POLICY
                    headers.append((b"content-security-policy", policy.encode()))
                    headers.append((b"x-frame-options", b"DENY"))
                message = {**message, "headers": headers}
            elif head and message["type"] == "http.response.body":
                if done[0]:
                    return  # the headers were the answer; a stream's later parts are not sent
                done[0] = True
                message = {"type": "http.response.body", "body": b"", "more_body": False}
            await send(message)

        await self.app(scope, receive, guarded)

    @staticmethod
    def _bearer(scope: Scope) -> bool:
        auth = _header(scope, b"authorization") or b""
        return auth[:7].lower() == b"bearer " and len(auth) > 7

    def _same_origin(self, origin: bytes, host: str) -> bool:
        text = origin.decode("latin-1").strip().lower()
        if text == "null":
            return False
        name = _host_name(text.split("://", 1)[-1].encode())
        return name == host or name in self.allowed
