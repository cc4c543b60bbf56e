"""What `metaskill serve` tells its user at start-up: the URL, the backends, the workers, and
"ready" once the API answers."""

from __future__ import annotations

import logging
import sys
import threading
import time
from urllib.parse import urlsplit, urlunsplit


def _write(text: str) -> None:
    sys.stdout.write(text + "\n")
    sys.stdout.flush()  # stdout may be a pipe; the lines are wanted as they happen


def describe_database(url: str) -> str:
    """The database in words, without its password."""
    from sqlalchemy.engine import make_url

    parsed = make_url(url)
    if parsed.get_backend_name() == "sqlite":
        return f"SQLite {parsed.database}"
    return f"{parsed.get_backend_name()} {parsed.render_as_string(hide_password=True)}"


def describe_redis(url: str, embedded: bool) -> str:
    """Redis in words, without its password."""
    parts = urlsplit(url)
    if parts.password:
        netloc = f"{parts.username or ''}:***@{parts.hostname}"
        netloc += f":{parts.port}" if parts.port else ""
        url = urlunsplit(parts._replace(netloc=netloc))
    return f"embedded Redis {url}" if embedded else f"Redis {url}"


def banner(
    base_url: str,
    database: str,
    redis: str,
    workers: int,
    api_workers: int,
) -> list[str]:
    """The start-up lines (before "ready")."""
    if workers > 0:
        crew = f"{workers} worker process{'es' if workers != 1 else ''} (restarted if one dies)"
    else:
        crew = "none here: run `metaskill worker` with the same DATABASE_URL and REDIS_URL"
    return [
        f"metaskill API on {base_url}  (docs: {base_url}/docs)",
        f"  database: {database}",
        f"  queue:    {redis}",
        f"  workers:  {crew}",
        f"  API processes: {api_workers}",
    ]


def local_url(host: str, port: int) -> str:
    """A URL this machine can reach the server at (a wildcard address means loopback)."""
    if host in ("0.0.0.0", "::", ""):
        host = "127.0.0.1"
    if ":" in host:
        host = f"[{host}]"
    return f"http://{host}:{port}"


def announce_ready(base_url: str, timeout_s: float = 120.0) -> threading.Thread:
    """Print "ready" from a background thread once `GET /health` answers (with what it says
    if the service cannot accept jobs), or say that it did not within `timeout_s`. No worker
    alive yet is not worth a note: the workers are starting (or run elsewhere)."""

    def wait() -> None:
        import httpx

        logging.getLogger("httpx").setLevel(logging.WARNING)  # not a line per poll
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            try:
                r = httpx.get(f"{base_url}/health", timeout=2.0)
            except httpx.HTTPError:
                time.sleep(0.1)
                continue
            try:
                status = r.json().get("status", "?")
            except ValueError:
                status = f"HTTP {r.status_code}"
            note = "" if r.status_code == 200 else f" (health: {status}; see {base_url}/health)"
            _write("ready" + note)
            return
        _write(f"not answering on {base_url} after {timeout_s:.0f} s")

    thread = threading.Thread(target=wait, name="ready-banner", daemon=True)
    thread.start()
    return thread


def print_banner(lines: list[str]) -> None:
    for line in lines:
        _write(line)
