"""With METASKILL_READ_TOKEN set, reads need it (or the API token): jobs, domains, their events
and pictures, the web UI (a browser is sent to sign in); the scene snapshot renders only for an
authorised caller. /health and the scene catalog stay open. `serve` beyond loopback refuses to start without an API token
unless METASKILL_ALLOW_ANONYMOUS=1."""

from __future__ import annotations

import uuid
from collections.abc import Iterator

import pytest
from fastapi.testclient import TestClient
from pydantic import SecretStr
from typer.testing import CliRunner

from app.main import create_app
from domains_store.settings import Settings
from metaskill.cli import app as cli
from metaskill.commands.service import anonymous_refusal

READ, WRITE = "read-secret", "write-secret"

READS = [
    "/jobs",
    "/jobs/00000000-0000-4000-8000-000000000000",
    "/jobs/00000000-0000-4000-8000-000000000000/events",
    "/domains",
    "/domains/pantry",
    "/domains/pantry/versions",
    "/scenes/rearrangement/snapshot.png",
]


@pytest.fixture
def closed(settings: Settings) -> Iterator[TestClient]:
    """The app with both tokens set, on a queue of its own."""
    mine = settings.model_copy(
        update={
            "redis_prefix": f"a-{uuid.uuid4().hex[:8]}",
            "read_token": SecretStr(READ),
            "api_token": SecretStr(WRITE),
        }
    )
    with TestClient(create_app(mine, reconciler=False)) as c:
        yield c


def _bearer(token: str) -> dict[str, str]:
    return {"Authorization": f"Bearer {token}"}


@pytest.mark.parametrize("path", READS)
def test_reads_need_a_token(closed: TestClient, path: str) -> None:
    for headers in ({}, _bearer("wrong"), {"Authorization": f"Basic {READ}"}):
        r = closed.get(path, headers=headers)
        assert r.status_code == 401, (path, headers, r.status_code)
        assert r.headers["www-authenticate"] == "Bearer"
    for token in (READ, WRITE):
        r = closed.get(path, headers=_bearer(token))
        assert r.status_code != 401, (path, token, r.text)


def test_a_page_sends_a_browser_without_a_user_to_sign_in(closed: TestClient) -> None:
    r = closed.get("/ui/domains/pantry?page=2", follow_redirects=False)
    assert r.status_code == 303
    assert r.headers["location"] == "/ui/login?next=/ui/domains/pantry%3Fpage%3D2"
    for headers in (_bearer("wrong"), {"Authorization": f"Basic {READ}"}):
        assert closed.get("/ui/", headers=headers, follow_redirects=False).status_code == 401
    assert closed.get("/ui/", headers=_bearer(READ)).status_code == 200


def test_the_snapshot_renders_only_for_an_authorised_caller(closed: TestClient) -> None:
    services = closed.app.state.services  # type: ignore[attr-defined]
    key = f"{services.settings.redis_prefix}:snapshot:rearrangement"
    assert closed.get("/scenes/rearrangement/snapshot.png").status_code == 401
    assert services.redis.get(key) is None and services.queue.count == 0  # nothing asked
    r = closed.get("/scenes/rearrangement/snapshot.png", headers=_bearer(READ))
    if r.status_code == 202:  # none rendered yet: now a worker is asked to
        assert services.redis.get(key) is not None and services.queue.count == 1
    else:
        assert r.status_code == 200 and r.headers["content-type"] == "image/png"
    services.queue.empty()


def test_open_routes_and_writes(closed: TestClient) -> None:
    assert closed.get("/health").status_code in (200, 503)
    assert closed.get("/scenarios").status_code == 200
    body = {"scene": "pantry", "goal": "(holding cube1)"}
    assert closed.post("/goals", json=body).status_code == 401
    r = closed.post("/goals", json=body, headers=_bearer(READ))  # a user, but of role read
    assert r.status_code == 403 and "role read" in r.json()["detail"]
    spec = closed.get("/openapi.json").json()
    assert "401" in spec["paths"]["/jobs/{job_id}"]["get"]["responses"]


def test_reads_are_open_without_a_read_token(client: TestClient) -> None:
    assert client.get("/jobs").status_code == 200


def test_serve_beyond_loopback_needs_a_token_or_anonymous_on_purpose(monkeypatch) -> None:  # type: ignore[no-untyped-def]
    for name in ("METASKILL_API_TOKEN", "METASKILL_ALLOW_ANONYMOUS"):
        monkeypatch.delenv(name, raising=False)
    bare = Settings()
    assert anonymous_refusal(bare, "127.0.0.1") is None
    assert "METASKILL_API_TOKEN" in (anonymous_refusal(bare, "0.0.0.0") or "")
    assert anonymous_refusal(bare.model_copy(update={"allow_anonymous": True}), "0.0.0.0") is None
    assert anonymous_refusal(bare.model_copy(update={"api_token": SecretStr("t")}), "::") is None
    result = CliRunner().invoke(cli, ["serve", "--host", "0.0.0.0", "--workers", "0"])
    assert result.exit_code == 2 and "refusing to serve" in result.output, result.output
