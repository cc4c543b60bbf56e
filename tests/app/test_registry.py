"""Registry features: aliases a robot pulls by name, moved with a history; forks with their
lineage."""

from __future__ import annotations

from fastapi.testclient import TestClient

from domains_store.db.store import commit_version
from scenarios.knowledge import scene_kb
from tests.app.conftest import new_domain


def _two_versions(client: TestClient, prefix: str) -> str:
    from dataclasses import replace

    from domains_store.model import Position

    services = client.app.state.services  # type: ignore[attr-defined]
    name = new_domain(services, prefix)
    kb = scene_kb("pantry")
    kb2 = replace(kb, positions=(*kb.positions, Position("p-x", (0.1, 0.2, 0.3))))
    commit_version(services.sessions, name, kb2, base_number=1, message="v2")
    return name


def test_an_alias_points_a_robot_at_a_version_and_keeps_its_history(client: TestClient) -> None:
    name = _two_versions(client, "alias")
    assert client.get(f"/domains/{name}/aliases").json() == []
    assert client.get(f"/domains/{name}/aliases/production/pddl").status_code == 404
    r = client.put(f"/domains/{name}/aliases/production", json={"version": 1, "note": "first"})
    assert r.status_code == 200 and r.json()["version"] == 1 and r.json()["moved"], r.text
    pulled = client.get(f"/domains/{name}/aliases/production/pddl")
    assert pulled.status_code == 200 and pulled.headers["x-version"] == "1"
    assert pulled.text == client.get(f"/domains/{name}/versions/1/pddl").text
    # moved to v2: the robot pulls v2, the history says where it was
    r = client.put(f"/domains/{name}/aliases/production", json={"version": 2})
    assert r.json()["moved"] and [h["version"] for h in r.json()["history"]] == [2, 1]
    assert client.get(f"/domains/{name}/aliases/production/pddl").headers["x-version"] == "2"
    again = client.put(f"/domains/{name}/aliases/production", json={"version": 2})
    assert again.status_code == 200 and not again.json()["moved"]
    assert len(again.json()["history"]) == 2, "setting it where it is records nothing"
    listed = client.get(f"/domains/{name}/aliases").json()
    assert [(a["alias"], a["version"]) for a in listed] == [("production", 2)]
    assert client.get(f"/domains/{name}/aliases/head/pddl").headers["x-version"] == "2"
    assert client.put(f"/domains/{name}/aliases/head", json={"version": 1}).status_code == 422
    assert client.put(f"/domains/{name}/aliases/lab", json={"version": 9}).status_code == 404
    assert client.put(f"/domains/{name}/aliases/BAD!", json={"version": 1}).status_code == 422


def test_a_fork_starts_from_any_version_and_names_its_origin(client: TestClient) -> None:
    name = _two_versions(client, "forkfrom")
    new = f"{name}-fork"
    r = client.post(f"/domains/{name}/fork", json={"name": new, "version": 2})
    assert r.status_code == 201, r.text
    out = r.json()
    assert out["forked_from"] == name and out["forked_version"] == 2 and out["head"] == 1
    v1 = client.get(f"/domains/{new}/versions/1").json()
    assert v1["content_hash"] == client.get(f"/domains/{name}/versions/2").json()["content_hash"]
    assert v1["message"] == f"forked from {name} version 2"
    assert client.get(f"/domains/{new}").json()["forked_from"] == name
    assert client.post(f"/domains/{name}/fork", json={"name": new}).status_code == 409
    assert client.post(f"/domains/{name}/fork", json={"name": "pantry"}).status_code == 409
    assert (
        client.post(f"/domains/{name}/fork", json={"name": "x1", "version": 7}).status_code == 404
    )


def test_the_domain_page_shows_aliases_and_lineage(client: TestClient) -> None:
    name = _two_versions(client, "aliasui")
    client.put(f"/domains/{name}/aliases/lab-robot-2", json={"version": 1, "note": "bench"})
    client.post(f"/domains/{name}/fork", json={"name": f"{name}-f"})
    page = client.get(f"/ui/domains/{name}").text
    assert "lab-robot-2" in page and f"/domains/{name}/aliases/lab-robot-2/pddl" in page
    assert 'id="alias-form"' in page
    fork = client.get(f"/ui/domains/{name}-f").text
    assert f'forked from <a href="/ui/domains/{name}">{name}</a> v2' in fork


def test_the_domains_list_follows_every_change(client: TestClient) -> None:
    """GET /domains is built once per state of the domains: a new domain, a new head, a
    restore, a rename and an archive each show at once."""

    def listed() -> dict[str, dict[str, object]]:
        page = client.get("/domains?limit=200&archived=true").json()
        return {d["name"]: d for d in page["items"]}

    name = _two_versions(client, "lst")
    assert listed()[name]["head"] == 2 and listed()[name]["versions"] == 2
    assert listed()[name] == listed()[name]  # served again from the cache, the same
    assert client.post(f"/domains/{name}/restore", json={"version": 1}).status_code == 201
    assert listed()[name]["versions"] == 3
    renamed = name + "-b"
    assert client.patch(f"/domains/{name}", json={"name": renamed}).status_code == 200
    now = listed()
    assert renamed in now and name not in now
    assert client.delete(f"/domains/{renamed}").status_code == 200
    assert listed()[renamed]["archived_at"] is not None
    assert renamed not in {d["name"] for d in client.get("/domains?limit=200").json()["items"]}
