"""What a lab leaving the service running needs of it: names that cannot be squatted, quotas
that hold under concurrent requests."""

from __future__ import annotations

import threading
import uuid
from collections.abc import Iterator

import pytest
from fastapi.testclient import TestClient

from app.main import create_app
from domains_store.db.store import count_domains
from domains_store.settings import Settings


def test_a_scenes_name_is_reserved_for_its_default_domain(client: TestClient) -> None:
    r = client.post("/domains", json={"name": "rearrangement", "scene": "pantry"})
    assert r.status_code == 409, r.text
    assert "reserved" in r.json()["detail"] or "already exists" in r.json()["detail"]
    r = client.post("/domains", json={"name": "pantry", "scene": "rearrangement"})
    assert r.status_code == 409, r.text
    # goals for the scene without `domain` still go to its own default domain
    r = client.post("/goals", json={"scene": "pantry", "goal": "(holding cube1)", "budget_s": 1})
    assert r.status_code == 202, r.text


@pytest.fixture
def capped(settings: Settings) -> Iterator[tuple[TestClient, int]]:
    app = create_app(settings, reconciler=False)
    with app.state.services.sessions() as s:
        have = count_domains(s)
    app.state.services.settings = settings.model_copy(update={"max_domains": have + 5})
    with TestClient(app) as c:
        yield c, have


def test_the_domain_quota_holds_under_concurrent_creates(capped) -> None:  # type: ignore[no-untyped-def]
    client, have = capped
    statuses: list[int] = []
    lock = threading.Lock()
    start = threading.Barrier(20)

    def create(i: int) -> None:
        start.wait()
        r = client.post(
            "/domains", json={"name": f"quota-{uuid.uuid4().hex[:8]}-{i}", "scene": "pantry"}
        )
        with lock:
            statuses.append(r.status_code)

    threads = [threading.Thread(target=create, args=(i,)) for i in range(20)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(60)
    assert sorted(statuses) == [201] * 5 + [403] * 15, statuses
    with client.app.state.services.sessions() as s:  # type: ignore[attr-defined]
        assert count_domains(s) == have + 5


def test_browsers_get_the_headers_and_forms_from_elsewhere_are_refused(client: TestClient) -> None:
    page = client.get("/ui/")
    assert page.status_code == 200
    csp = page.headers["content-security-policy"]
    assert "frame-ancestors 'none'" in csp and "default-src 'self'" in csp
    assert page.headers["x-frame-options"] == "DENY"
    assert page.headers["x-content-type-options"] == "nosniff"
    assert client.get("/domains").headers["x-content-type-options"] == "nosniff"
    assert "frame-ancestors 'none'" in client.get("/docs").headers["content-security-policy"]
    # a cross-site form post (no body, or a form body) is refused; JSON from a script is not
    job = client.post("/goals", json={"scene": "pantry", "goal": "(holding cube1)", "budget_s": 1})
    job_id = job.json()["job_id"]
    form = client.post(
        f"/jobs/{job_id}/cancel",
        content=b"",
        headers={
            "content-type": "application/x-www-form-urlencoded",
            "origin": "http://evil.example",
        },
    )
    assert form.status_code == 415, form.text
    other = client.post(f"/jobs/{job_id}/cancel", headers={"origin": "http://evil.example"})
    assert other.status_code == 403, other.text
    same = client.post(f"/jobs/{job_id}/cancel", headers={"origin": "http://testserver"})
    assert same.status_code in (202, 409), same.text
    # HEAD answers as GET does, without a body
    head = client.head("/domains")
    assert head.status_code == 200 and head.content == b""
    assert head.headers["content-type"].startswith("application/json")
    # the /ui redirect never echoes the Host it was given
    r = client.get("/ui", follow_redirects=False, headers={"host": "evil.example"})
    assert r.status_code == 307 and r.headers["location"] == "/ui/"


def test_only_the_allowed_hosts_are_served(settings: Settings) -> None:
    app = create_app(settings.model_copy(update={"allowed_hosts": "localhost,127.0.0.1"}))
    with TestClient(app, base_url="http://localhost") as c:
        assert c.get("/health").status_code == 200
        rebound = c.get("/health", headers={"host": "evil.example:8000"})
        assert rebound.status_code == 400 and "not served" in rebound.text


def test_the_sqlite_file_is_the_owners_alone(tmp_path) -> None:  # type: ignore[no-untyped-def]
    from domains_store.db import upgrade

    path = tmp_path / "m.sqlite"
    upgrade(f"sqlite:///{path}")
    assert path.stat().st_mode & 0o777 == 0o600
