"""Webhooks against a receiver on loopback: HMAC-signed POSTs on a version created, an alias
moved and a job finished; a receiver that fails is tried again with backoff; the log says how
each delivery went."""

from __future__ import annotations

import hashlib
import hmac
import json
import threading
import time
import uuid
from collections.abc import Iterator
from dataclasses import replace
from http.server import BaseHTTPRequestHandler, HTTPServer
from typing import Any

import pytest
from fastapi.testclient import TestClient

from app.main import create_app
from domains_store.db.store import commit_version
from domains_store.db.webhooks import deliver_due
from domains_store.model import Position
from domains_store.settings import Settings
from scenarios.knowledge import scene_kb
from tests.app.conftest import fresh_database, new_domain


class Receiver:
    """An HTTP receiver on loopback that records what it gets and fails the first `fail`."""

    def __init__(self, fail: int = 0) -> None:
        self.got: list[tuple[dict[str, str], bytes]] = []
        self.fail = fail
        outer = self

        class Handler(BaseHTTPRequestHandler):
            def do_POST(self) -> None:
                body = self.rfile.read(int(self.headers["Content-Length"]))
                outer.got.append(({k.lower(): v for k, v in self.headers.items()}, body))
                code = 500 if outer.fail > 0 else 204
                outer.fail -= 1
                self.send_response(code)
                self.end_headers()

            def log_message(self, *args: Any) -> None:
                pass

        self.server = HTTPServer(("127.0.0.1", 0), Handler)
        self.url = f"http://127.0.0.1:{self.server.server_port}/hook"
        threading.Thread(target=self.server.serve_forever, daemon=True).start()

    def close(self) -> None:
        self.server.shutdown()


@pytest.fixture(scope="module")
def own_settings(
    settings: Settings, tmp_path_factory: pytest.TempPathFactory
) -> Iterator[Settings]:
    """The session's settings on a database and queue of the module's own: no other app's
    sender (the session client's reconciler) nor worker acts on these tests' deliveries."""
    with fresh_database(tmp_path_factory.mktemp("hooks-db")) as url:
        yield settings.model_copy(
            update={"database_url": url, "redis_prefix": f"mst-hooks-{uuid.uuid4().hex[:8]}"}
        )


@pytest.fixture
def client(own_settings: Settings) -> Iterator[TestClient]:
    # no reconciler nor sender thread: the test delivers itself, step by step
    with TestClient(create_app(own_settings, reconciler=False)) as c:
        # receivers an earlier test of the module left are removed, so `_deliver` sends only
        # to this test's
        for hook in c.get("/webhooks").json():
            c.delete(f"/webhooks/{hook['id']}")
        yield c


def _deliver(client: TestClient, rounds: int = 1) -> None:
    for _ in range(rounds):
        deliver_due(client.app.state.services.sessions)  # type: ignore[attr-defined]


def test_events_reach_a_receiver_signed(client: TestClient) -> None:
    receiver = Receiver()
    try:
        made = client.post("/webhooks", json={"url": receiver.url})
        assert made.status_code == 201, made.text
        hook = made.json()
        secret = hook["secret"]
        assert secret and set(hook["events"]) == {
            "version.created",
            "alias.moved",
            "job.finished",
            "domain.archived",
            "domain.renamed",
        }
        listed = [h for h in client.get("/webhooks").json() if h["id"] == hook["id"]]
        assert listed and listed[0]["secret"] is None, "the secret is shown once"
        services = client.app.state.services  # type: ignore[attr-defined]
        name = new_domain(services, "hook")  # version 1: an event
        kb = scene_kb("pantry")
        kb2 = replace(kb, positions=(*kb.positions, Position("p-h", (0.1, 0.1, 0.1))))
        commit_version(services.sessions, name, kb2, base_number=1, message="v2")
        client.put(f"/domains/{name}/aliases/production", json={"version": 2})
        job = client.post(
            "/goals", json={"scene": "pantry", "domain": name, "goal": "(holding cube1)"}
        )
        client.post(f"/jobs/{job.json()['job_id']}/cancel")  # a queued job cancelled: finished
        _deliver(client)
        events = []
        for headers, body in receiver.got:
            expected = "sha256=" + hmac.new(secret.encode(), body, hashlib.sha256).hexdigest()
            assert headers["x-metaskill-signature"] == expected
            data = json.loads(body)
            assert data["event"] == headers["x-metaskill-event"]
            if data["payload"].get("domain") == name:
                events.append((data["event"], data["payload"]))
        kinds = [e for e, _ in events]
        assert kinds.count("version.created") == 2, kinds
        assert ("alias.moved", 2) in [(e, p.get("version")) for e, p in events]
        finished = [p for e, p in events if e == "job.finished"]
        assert finished and finished[0]["status"] == "cancelled"
        log = client.get(f"/webhooks/{hook['id']}/deliveries").json()
        assert log and all(d["status"] == "delivered" and d["attempts"] == 1 for d in log)
        page = client.get("/ui/webhooks").text  # the delivery log in the UI
        assert receiver.url in page and "delivered" in page and "alias.moved" in page
    finally:
        receiver.close()
        client.delete(f"/webhooks/{hook['id']}")


def test_a_failing_receiver_is_tried_again_with_backoff(client: TestClient) -> None:
    receiver = Receiver(fail=2)
    hook = client.post(
        "/webhooks", json={"url": receiver.url, "events": ["version.created"]}
    ).json()
    try:
        services = client.app.state.services  # type: ignore[attr-defined]
        new_domain(services, "hookfail")
        _deliver(client)
        (first,) = client.get(f"/webhooks/{hook['id']}/deliveries").json()
        assert first["status"] == "pending" and first["attempts"] == 1
        assert first["last_status"] == 500 and "500" in first["last_error"]
        _deliver(client)  # not due yet: nothing sent
        assert len(receiver.got) == 1
        deadline = time.monotonic() + 10
        while time.monotonic() < deadline:
            _deliver(client)
            (d,) = client.get(f"/webhooks/{hook['id']}/deliveries").json()
            if d["status"] != "pending":
                break
            time.sleep(0.2)
        assert d["status"] == "delivered" and d["attempts"] == 3, d
        assert len(receiver.got) == 3
    finally:
        receiver.close()
        client.delete(f"/webhooks/{hook['id']}")


def test_webhooks_need_a_good_address_and_can_be_removed(client: TestClient) -> None:
    assert client.post("/webhooks", json={"url": "ftp://x"}).status_code == 422
    assert client.post("/webhooks", json={"url": "http://;Ojt\u00ca/"}).status_code == 422
    bad_secret = {"url": "http://127.0.0.1:9/x", "secret": "0" * 15 + "\x00"}
    assert client.post("/webhooks", json=bad_secret).status_code == 422
    assert client.post("/webhooks", json={"url": "http://x", "events": ["nope"]}).status_code == 422
    hook = client.post("/webhooks", json={"url": "http://127.0.0.1:9/x"}).json()
    assert client.delete(f"/webhooks/{hook['id']}").status_code == 204
    assert client.delete(f"/webhooks/{hook['id']}").status_code == 404
    assert client.get(f"/webhooks/{hook['id']}/deliveries").status_code == 404


def test_two_senders_at_once_try_a_delivery_once(client: TestClient) -> None:
    """Several API processes send from one database: each due try is made by one of them."""
    receiver = Receiver()
    hook = client.post(
        "/webhooks", json={"url": receiver.url, "events": ["version.created"]}
    ).json()
    try:
        services = client.app.state.services  # type: ignore[attr-defined]
        new_domain(services, "hooktwo")
        start = threading.Barrier(4)
        tried: list[int] = []

        def send() -> None:
            start.wait()
            tried.append(deliver_due(services.sessions))

        senders = [threading.Thread(target=send) for _ in range(4)]
        for t in senders:
            t.start()
        for t in senders:
            t.join(30)
        (d,) = client.get(f"/webhooks/{hook['id']}/deliveries").json()
        assert d["status"] == "delivered" and d["attempts"] == 1, d
        assert len(receiver.got) == 1 and sum(tried) == 1, tried
    finally:
        receiver.close()
        client.delete(f"/webhooks/{hook['id']}")
