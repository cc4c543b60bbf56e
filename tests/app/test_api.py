"""The API without workers: bad input gets 4xx naming the culprit, tokens, limits, history."""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import replace

import pytest
from fastapi.testclient import TestClient
from pydantic import SecretStr

from app.main import create_app
from domains_store.db.store import commit_version
from domains_store.model import Action, MetaAction, MetaStep, Param, pos
from domains_store.settings import Settings
from scenarios.knowledge import initial_kb
from tests.app.conftest import new_domain

GOAL = {"scene": "pantry", "goal": "(holding cube1)"}


@pytest.mark.parametrize(
    ("body", "culprit"),
    [
        ({"scene": "pantry", "goal": "(flying cube1)"}, "unknown predicate 'flying'"),
        ({"scene": "pantry", "goal": "(inside container1)"}, "takes 2 arguments, got 1"),
        ({"scene": "pantry", "goal": "(inside cube1 container1)"}, "object 'cube1' is an item"),
        ({"scene": "pantry", "goal": "(holding ghost)"}, "unknown object 'ghost'"),
        ({"scene": "pantry", "goal": "(holding ?x)"}, "variable"),
        ({"scene": "pantry", "goal": "(or (holding cube1))"}, "or"),
        ({"scene": "pantry", "goal": "(holding cube1"}, "unclosed"),
        ({"scene": "pantry", "goal": "(= cube1 cube1)"}, "equality"),
        ({"scene": "atlantis", "goal": "(holding cube1)"}, "unknown scene 'atlantis'"),
        ({"scene": "pantry", "variant": "truth", "goal": "(holding cube1)"}, "no variant"),
        ({"scene": "pantry", "variant": "nope", "goal": "(holding cube1)"}, "no variant"),
        ({**GOAL, "budget_s": 0}, "budget_s"),
        ({**GOAL, "budget_s": 10**6}, "budget_s"),
        ({**GOAL, "method": "MAGIC"}, "method"),
        ({**GOAL, "seed": -1}, "seed"),
        ({**GOAL, "domain": "Bad Name"}, "domain"),
        ({**GOAL, "domain": "x" * 101}, "domain"),
        ({**GOAL, "scene": "../../etc"}, "scene"),
        ({**GOAL, "variant": "../truth"}, "variant"),
        ({**GOAL, "goal": "(holding cube1) " * 200}, "goal"),
        ({**GOAL, "surprise": 1}, "surprise"),
        ({"goal": "(holding cube1)"}, "scene"),
        ({**GOAL, "scenario": "zz"}, "unknown scenario 'zz'"),
        ({**GOAL, "scenario": "a"}, "scenario 'a' is in scene 'rearrangement'"),
        ({"scene": "pantry"}, "goal"),
    ],
)
def test_bad_goals_get_422_naming_the_culprit(client: TestClient, body: dict, culprit: str) -> None:
    r = client.post("/goals", json=body)
    assert r.status_code == 422, r.text
    assert culprit in r.text


@pytest.mark.parametrize(
    ("extra", "culprit"),
    [
        ({"sequence": ["fly"]}, "unknown skill 'fly'"),
        ({"sequence": ["place"], "parameters": [{"thing": "lid1"}]}, "no parameter 'thing'"),
        ({"sequence": ["place"], "parameters": [{"obj": "ghost"}]}, "unknown object 'ghost'"),
        (
            {"sequence": ["put-in"], "parameters": [{"i": "cube1", "c": "cube2"}]},
            "object 'cube2' is an item",
        ),
        ({"sequence": ["place", "place"], "parameters": [{"obj": "lid1"}]}, "one mapping per"),
        ({"sequence": []}, "sequence"),
        ({"sequence": ["place"] * 17}, "sequence"),
        ({"sequence": ["Place"]}, "sequence"),
        ({"sequence": ["place"], "parameters": [{"?obj": "lid1"}]}, "parameters"),
    ],
)
def test_bad_demonstrations_get_422(client: TestClient, extra: dict, culprit: str) -> None:
    r = client.post("/demonstrations", json={"scene": "pantry", "goal": "(holding cube1)", **extra})
    assert r.status_code == 422, r.text
    assert culprit in r.text


def test_malformed_and_oversized_bodies(client: TestClient) -> None:
    r = client.post("/goals", content=b"{not json", headers={"content-type": "application/json"})
    assert r.status_code == 400
    big = {"scene": "pantry", "goal": "(holding cube1)", "pad": "x" * 70000}
    assert client.post("/goals", json=big).status_code == 413
    assert client.post("/goals", content=b"[1, 2]").status_code == 422


def test_domain_of_another_scene_conflicts(client: TestClient, settings: Settings) -> None:
    name = new_domain(client.app.state.services, "d")
    assert client.post("/goals", json={**GOAL, "domain": name}).status_code == 202
    # A scene that exists but differs would be a 409; with one scene, rename the binding.
    from domains_store.db.models import Domain

    with client.app.state.services.sessions() as s:  # type: ignore[attr-defined]
        d = s.query(Domain).filter_by(name=name).one()
        d.scene = "elsewhere"
        s.commit()
    r = client.post("/goals", json={**GOAL, "domain": name})
    assert r.status_code == 409 and "belongs to scene" in r.text


def test_not_found(client: TestClient) -> None:
    assert client.get("/jobs/0000").status_code == 404
    assert client.get("/jobs/not-a-uuid!").status_code == 422
    assert client.post("/jobs/0000/cancel").status_code == 404
    assert client.get("/jobs/0000/events").status_code == 404
    assert client.get("/domains/nowhere").status_code == 404
    assert client.get("/domains/nowhere/versions").status_code == 404
    assert client.get("/domains/pantry-x/versions/0").status_code == 422
    assert client.get("/scenes/pantry/snapshot.png").status_code == 404
    assert client.get("/scenes/atlantis/snapshot.png").status_code == 404


@pytest.fixture(scope="module")
def token_client(settings: Settings) -> Iterator[TestClient]:
    app = create_app(
        settings.model_copy(update={"api_token": SecretStr("s3cret")}), reconciler=False
    )
    with TestClient(app) as c:
        yield c


def test_tokens(token_client: TestClient) -> None:
    c = token_client
    assert c.post("/goals", json=GOAL).status_code == 401
    bad = {"Authorization": "Bearer wrong"}
    assert c.post("/goals", json=GOAL, headers=bad).status_code == 401
    assert (
        c.post("/goals", json=GOAL, headers={"Authorization": "Basic czNjcmV0"}).status_code == 401
    )
    assert c.post("/domains/pantry/restore", json={"version": 1}).status_code == 401
    assert c.post("/jobs/0000/cancel").status_code == 401
    ok = {"Authorization": "Bearer s3cret"}
    r = c.post("/goals", json=GOAL, headers=ok)
    assert r.status_code == 202, r.text
    assert c.get(r.json()["status_url"]).status_code == 200  # reading needs no token
    assert c.get("/domains").status_code == 200


def test_history_pddl_diff_restore(client: TestClient) -> None:
    name = new_domain(client.app.state.services, "h")
    r = client.post("/goals", json={**GOAL, "domain": name})
    assert r.status_code == 202
    services = client.app.state.services  # type: ignore[attr-defined]
    kb = initial_kb("pantry")
    assert kb is not None
    meta = MetaAction(
        Action(
            "put-inside-2",
            (Param("?i", "item"), Param("?c", "container")),
            (pos("on-shelf", "?i"),),
            (pos("inside", "?c", "?i"),),
        ),
        (MetaStep("grasp", (("?obj", "?i"),)), MetaStep("put-in", (("?i", "?i"), ("?c", "?c")))),
    )
    kb2 = replace(kb, domain=kb.domain.with_meta_action(meta))
    assert (
        commit_version(services.sessions, name, kb2, base_number=1, message="learned").number == 2
    )

    d = client.get(f"/domains/{name}").json()
    assert (d["head"], d["versions"], d["scene"]) == (2, 2, "pantry")
    assert name in [x["name"] for x in client.get("/domains?limit=200").json()["items"]]
    page = client.get(f"/domains/{name}/versions?limit=1").json()
    assert [v["number"] for v in page["items"]] == [2] and page["total"] == 2
    page = client.get(f"/domains/{name}/versions?limit=1&offset=1").json()
    assert [v["number"] for v in page["items"]] == [1]
    oldest = client.get(f"/domains/{name}/versions?order=oldest").json()
    assert [v["number"] for v in oldest["items"]] == [1, 2]
    v2 = client.get(f"/domains/{name}/versions/2").json()
    assert v2["is_head"] and v2["parent"] == 1
    assert v2["changes"]["meta_actions"]["added"] == ["put-inside-2"]
    pddl = client.get(f"/domains/{name}/versions/2/pddl")
    assert pddl.status_code == 200 and pddl.headers["content-type"].startswith("text/plain")
    assert "(:action put-inside-2" in pddl.text and "; meta-action: grasp -> put-in" in pddl.text
    assert client.get(f"/domains/{name}/versions/3").status_code == 404

    diff = client.get(f"/domains/{name}/diff", params={"from": 1, "to": 2}).json()
    assert diff["changes"]["meta_actions"]["added"] == ["put-inside-2"]
    assert "+  (:action put-inside-2" in diff["unified"]
    back = client.get(f"/domains/{name}/diff", params={"from": 2, "to": 1}).json()
    assert back["changes"]["meta_actions"]["removed"] == ["put-inside-2"]
    assert client.get(f"/domains/{name}/diff", params={"from": 1, "to": 9}).status_code == 404

    r = client.post(f"/domains/{name}/restore", json={"version": 1})
    assert r.status_code == 201 and r.json() == {
        "domain": name,
        "head": 3,
        "created": True,
        "restored_from": 1,
    }
    assert (
        client.get(f"/domains/{name}/versions/3").json()["kb"]
        == client.get(f"/domains/{name}/versions/1").json()["kb"]
    )
    assert client.post(f"/domains/{name}/restore", json={"version": 1}).json()["created"] is False
    assert client.post(f"/domains/{name}/restore", json={"version": 7}).status_code == 404
    assert client.post(f"/domains/{name}/restore", json={"version": 0}).status_code == 422


def test_scenarios_and_health(client: TestClient) -> None:
    catalog = client.get("/scenarios").json()
    scenes = {s["name"]: s for s in catalog["scenes"]}
    assert scenes["rearrangement"]["kind"] == "pybullet"
    rows = {r["id"]: r for r in catalog["scenarios"]}
    assert rows["a"]["scene"] == "rearrangement" and rows["a"]["goal"]
    assert scenes["pantry"]["kind"] == "pddl"
    assert "inside" in scenes["pantry"]["predicates"]
    assert scenes["pantry"]["objects"]["cube1"] == ["item"]
    h = client.get("/health")
    assert h.status_code == 200 and h.json()["database"] == "ok" and h.json()["redis"] == "ok"


def test_jobs_listing_and_cancel_of_a_queued_job(client: TestClient) -> None:
    name = new_domain(client.app.state.services, "q")
    ids = [client.post("/goals", json={**GOAL, "domain": name}).json()["job_id"] for _ in range(3)]
    page = client.get("/jobs", params={"domain": name}).json()
    assert page["total"] == 3 and {j["id"] for j in page["items"]} == set(ids)
    assert (
        client.get("/jobs", params={"domain": name, "kind": "demonstration"}).json()["total"] == 0
    )
    assert client.get("/jobs", params={"status": "bogus"}).status_code == 422
    # A job no worker has taken yet (inserted as queued; its RQ job does not exist).
    import uuid

    from domains_store.db.models import Job

    queued = str(uuid.uuid4())
    with client.app.state.services.sessions() as s:  # type: ignore[attr-defined]
        s.add(
            Job(
                id=queued,
                kind="goal",
                domain=name,
                scene="pantry",
                status="queued",
                request={"goal": "(holding cube1)", "domain": name, "scene": "pantry"},
                progress={},
                timeout_s=60,
                rq_id=queued,
            )
        )
        s.commit()
    r = client.post(f"/jobs/{queued}/cancel")
    assert r.status_code == 202 and r.json()["status"] == "cancelled"
    assert r.json()["result"]["outcome"] == "cancelled"
    assert client.post(f"/jobs/{queued}/cancel").status_code == 409
    events = client.get(f"/jobs/{queued}/events").text
    assert "event: end" in events and '"cancelled"' in events


def test_the_api_never_imports_the_workers(settings: Settings) -> None:
    """The API enqueues by dotted name: serving requests loads neither the workers nor
    PyBullet."""
    import json
    import subprocess
    import sys

    from tests.app.conftest import REPO, settings_env

    code = """
import sys
from fastapi.testclient import TestClient
from app.main import create_app
with TestClient(create_app(reconciler=False)) as c:
    assert c.get("/scenarios").status_code == 200
    assert c.post("/goals", json={"scene": "pantry", "goal": "(holding cube1)"}).status_code == 202
    assert c.get("/domains/pantry/versions").status_code == 200
print(sorted(m for m in sys.modules if m.split(".")[0] in ("workers", "pybullet")))
"""
    out = subprocess.run(
        [sys.executable, "-c", code],
        env=settings_env(settings),
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert out.returncode == 0, out.stderr
    assert json.loads(out.stdout.strip().splitlines()[-1].replace("'", '"')) == []
