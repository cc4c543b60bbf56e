"""The API documentation works offline and says what the API does: Swagger UI and ReDoc load
only from the service itself, each route lists the errors it returns, every SSE event type is
documented, and the schema states the rules the validators apply."""

from __future__ import annotations

import re
from pathlib import Path

import pytest
from fastapi.testclient import TestClient

from app.events import event_names

REPO = Path(__file__).resolve().parents[2]


@pytest.mark.parametrize("page", ["/docs", "/redoc"])
def test_docs_pages_load_nothing_from_outside(client: TestClient, page: str) -> None:
    r = client.get(page)
    assert r.status_code == 200 and r.headers["content-type"].startswith("text/html")
    html = r.text
    assert "http://" not in html and "https://" not in html and "//cdn" not in html
    refs = re.findall(r'(?:src|href)="([^"]+)"', html)
    assert refs, html
    for ref in refs:
        assert ref.startswith("/"), ref
        asset = client.get(ref)
        assert asset.status_code == 200 and len(asset.content) > 1000, ref
    spec = re.search(r"(?:url: '|spec-url=\")([^'\"]+)", html)
    assert spec and client.get(spec.group(1)).status_code == 200


def test_swagger_ui_does_not_call_the_online_validator(client: TestClient) -> None:
    html = client.get("/docs").text
    assert '"validatorUrl": null' in html


def _operations(client: TestClient) -> dict[tuple[str, str], dict]:
    paths = client.get("/openapi.json").json()["paths"]
    return {(m.upper(), p): op for p, item in paths.items() for m, op in item.items()}


def test_each_route_lists_the_errors_it_returns(client: TestClient) -> None:
    ops = _operations(client)
    codes = {k: {c for c in op["responses"] if c[0] in "45"} for k, op in ops.items()}
    assert codes[("GET", "/scenarios")] == set()
    # this service has no tokens nor users: no route answers 401 (`tests/app/test_users.py`
    # has the document of one that does)
    assert codes[("POST", "/goals")] == {*("400", "403", "404", "409", "413", "422", "429", "503")}
    assert codes[("GET", "/jobs/{job_id}")] == {"404", "422", "503"}
    assert codes[("POST", "/jobs/{job_id}/cancel")] == {"404", "409", "422", "503"}
    assert codes[("POST", "/domains")] == {"400", "403", "409", "413", "422", "503"}
    assert codes[("GET", "/domains")] == {"422", "503"}
    # and say what they mean there, not only in general
    goal_404 = ops[("POST", "/goals")]["responses"]["404"]["description"]
    assert "POST /domains" in goal_404
    assert "finished" in ops[("POST", "/jobs/{job_id}/cancel")]["responses"]["409"]["description"]


def _emitted_event_types() -> set[str]:
    """Every event type the code sends: the explorer's `emit("name", ...)` calls and the
    `{"type": "name", ...}` events of the worker and the API."""
    found: set[str] = set()
    json_schema_types = {"string", "object", "array", "integer", "number", "boolean", "null"}
    for folder in ("app", "workers", "domains_store"):
        for path in (REPO / folder).rglob("*.py"):
            text = path.read_text()
            found.update(re.findall(r"emit\(\s*\"([a-z_]+)\"", text))  # emit, ctx.emit, _emit
            found.update(re.findall(r"\{\"type\": \"([a-z_]+)\"", text))
    return found - json_schema_types


def test_every_event_type_is_documented(client: TestClient) -> None:
    sent = _emitted_event_types()
    assert {"status", "phase", "iteration", "result", "end", "extended", "mcts"} <= sent
    assert sent <= event_names(), sorted(sent - event_names())
    doc = _operations(client)[("GET", "/jobs/{job_id}/events")]["responses"]["200"]
    for name in event_names():
        assert f"| `{name}` |" in doc["description"], name


def test_schema_states_the_rules_the_validators_apply(client: TestClient) -> None:
    spec = client.get("/openapi.json").json()
    goal = spec["components"]["schemas"]["GoalIn"]
    required_sets = [[a["required"] for a in rule["anyOf"]] for rule in goal["allOf"]]
    assert [["scene"], ["scenario"]] in required_sets and [["goal"], ["scenario"]] in required_sets
    events = _operations(client)[("GET", "/jobs/{job_id}/events")]
    (header,) = [p for p in events["parameters"] if p["name"] == "Last-Event-ID"]
    assert header["in"] == "header" and header["schema"]["type"] == "string"
    assert "anyOf" not in header["schema"]  # not nullable: a header is there or not
    r = client.get("/jobs/0000/events", headers={"Last-Event-ID": "null"})
    assert r.status_code == 422
