"""Every scene known from its data, over the API: GET /scenarios lists the simulated scene's
objects, predicates, skills and variants; goals and demonstrations on a fresh domain are
checked before a job exists; domains are made explicitly (POST /domains) or are the scene's
default."""

from __future__ import annotations

from pathlib import Path

import pytest
from fastapi.testclient import TestClient

from domains_store.settings import Settings
from tests.app.conftest import unique

SIM = "rearrangement"


def test_scenarios_list_the_simulated_scene_from_its_data(client: TestClient) -> None:
    scenes = {s["name"]: s for s in client.get("/scenarios").json()["scenes"]}
    sim = scenes[SIM]
    # the shape the web UI builds on, filled for the simulated scene too
    assert {
        "name",
        "kind",
        "description",
        "predicates",
        "skills",
        "objects",
        "snapshot_url",
    } <= set(sim)
    assert sim["kind"] == "pybullet" and sim["default_domain"] == SIM
    assert sim["objects"]["cube1"] == ["item", "item-graspable", "item-loose"]
    assert sim["objects"]["drawer1"] == ["item", "item-graspable", "item-part"]
    assert sim["objects"]["table"] == ["item"]
    assert "place" in sim["skills"] and "inside" in sim["predicates"]
    place = next(s for s in sim["skill_details"] if s["name"] == "place")
    assert place["parameters"] == [
        {"name": "obj", "type": "item-loose"},
        {"name": "pos", "type": "position"},
        {"name": "gid", "type": "grasp_id"},
        {"name": "rob", "type": "robot"},
    ]
    inside = next(p for p in sim["predicate_details"] if p["name"] == "inside")
    assert [p["type"] for p in inside["parameters"]] == ["item", "item"]
    assert sim["constants"]["robot1"] == "robot" and "origin" in sim["positions"]
    assert {"name": "item-loose", "parent": "item-graspable"} in sim["types"]
    assert {v["name"] for v in sim["variants"]} == {"d-cube", "d-duck"}
    assert {v["name"] for v in scenes["pantry"]["variants"]} == {"large", "open"}


@pytest.fixture(scope="module")
def fresh_sim_domain(client: TestClient) -> str:
    name = unique("fresh")
    r = client.post("/domains", json={"name": name, "scene": SIM})
    assert r.status_code == 201, r.text
    assert r.json()["head"] == 1 and r.json()["versions"] == 1
    return name


@pytest.mark.parametrize(
    ("body", "culprit"),
    [
        ({"goal": "(on cupboard ghost)"}, "unknown object 'ghost'"),
        ({"goal": "(floating cube1)"}, "unknown predicate 'floating'"),
        ({"goal": "(inside container1)"}, "takes 2 arguments, got 1"),
        ({"goal": "(open robot1)"}, "object 'robot1' is a robot"),
        ({"goal": "()"}, "goal: empty"),
        ({"goal": "(and)"}, "goal: empty"),
        ({"goal": "(on cupboard cube1)", "variant": "d-lego"}, "no variant 'd-lego'"),
    ],
)
def test_goals_on_a_fresh_simulated_domain_get_422_naming_the_culprit(
    client: TestClient, fresh_sim_domain: str, body: dict, culprit: str
) -> None:
    r = client.post("/goals", json={"scene": SIM, "domain": fresh_sim_domain, **body})
    assert r.status_code == 422, r.text
    assert culprit in r.text
    jobs = client.get("/jobs", params={"domain": fresh_sim_domain}).json()
    assert jobs["total"] == 0  # checked before any job exists


@pytest.mark.parametrize(
    ("demo", "culprit"),
    [
        ({"sequence": ["teleport"]}, "unknown skill 'teleport'"),
        ({"sequence": ["place"], "parameters": [{"thing": "cube1"}]}, "no parameter 'thing'"),
        ({"sequence": ["place"], "parameters": [{"obj": "ghost"}]}, "unknown object 'ghost'"),
        ({"sequence": ["place"], "parameters": [{"obj": "table"}]}, "object 'table' is an item"),
    ],
)
def test_demonstrations_on_a_fresh_simulated_domain_get_422(
    client: TestClient, fresh_sim_domain: str, demo: dict, culprit: str
) -> None:
    body = {"scene": SIM, "domain": fresh_sim_domain, "goal": "(on cupboard cube1)", **demo}
    r = client.post("/demonstrations", json=body)
    assert r.status_code == 422, r.text
    assert culprit in r.text


def test_a_good_goal_on_the_fresh_domain_is_accepted(
    client: TestClient, fresh_sim_domain: str
) -> None:
    r = client.post(
        "/goals",
        json={
            "scene": SIM,
            "domain": fresh_sim_domain,
            "goal": "(on cupboard cube1)",
            "variant": "d-cube",
        },
    )
    assert r.status_code == 202, r.text
    job = client.get(r.json()["status_url"]).json()
    assert job["request"]["goal"] == "(on cupboard cube1)" and job["base_version"] == 1


def test_no_silent_new_domains(client: TestClient) -> None:
    typo = unique("typo")
    r = client.post("/goals", json={"scene": "pantry", "domain": typo, "goal": "(holding cube1)"})
    assert r.status_code == 404, r.text
    assert f"unknown domain '{typo}'" in r.text and "POST /domains" in r.text
    assert client.get(f"/domains/{typo}").status_code == 404
    # the scene's default domain is made on first use
    r = client.post("/goals", json={"scene": "pantry", "goal": "(holding cube1)"})
    assert r.status_code == 202, r.text
    assert client.get("/domains/pantry").json()["scene"] == "pantry"


def test_post_domains(client: TestClient) -> None:
    name = unique("made")
    r = client.post("/domains", json={"name": name, "scene": "pantry"})
    assert r.status_code == 201, r.text
    assert (r.json()["name"], r.json()["scene"], r.json()["head"]) == (name, "pantry", 1)
    v1 = client.get(f"/domains/{name}/versions/1").json()
    assert v1["message"] == "initial knowledge of scene pantry"
    again = client.post("/domains", json={"name": name, "scene": SIM})
    assert again.status_code == 409 and "already exists" in again.text
    assert (
        client.post("/domains", json={"name": unique("x"), "scene": "atlantis"}).status_code == 422
    )
    assert client.post("/domains", json={"name": "Bad Name", "scene": "pantry"}).status_code == 422
    assert client.post("/domains", json={"name": unique("x")}).status_code == 422
    r = client.post("/goals", json={"scene": "pantry", "domain": name, "goal": "(holding cube1)"})
    assert r.status_code == 202, r.text


def test_a_scene_bundle_of_ones_own_is_served(
    settings: Settings, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A bundle in METASKILL_SCENES: listed with its scenario table, and goals in it and its
    scenarios accepted like the package's."""
    from typer.testing import CliRunner

    from app.main import create_app
    from metaskill.cli import app as cli
    from scenarios.catalog import SCENES_ENV, use_scene_dirs

    name = unique("lab")
    made = CliRunner().invoke(cli, ["scene", "new", name, str(tmp_path), "--table"])
    assert made.exit_code == 0, made.output
    monkeypatch.setenv(SCENES_ENV, str(tmp_path))
    use_scene_dirs([])
    try:
        with TestClient(create_app(settings, reconciler=False)) as c:
            catalog = c.get("/scenarios").json()
            assert name in {s["name"] for s in catalog["scenes"]}
            prefix = "".join(ch for ch in name if ch.isalnum())
            row = next(r for r in catalog["scenarios"] if r["id"] == prefix + "c1")
            assert row["scene"] == name and row["goal"] == "(inside container1 cube1)"
            r = c.post("/goals", json={"scenario": prefix + "c1", "budget_s": 5})
            assert r.status_code == 202, r.text
            job = c.get(f"/jobs/{r.json()['job_id']}").json()
            assert job["scene"] == name and job["domain"] == name
            c.post(f"/jobs/{job['id']}/cancel")  # this test's workers do not know the scene
            # the scene's own words: an object it lacks is refused naming the scene's objects
            bad = c.post("/goals", json={"scene": name, "goal": "(inside container1 nothing)"})
            assert bad.status_code == 422 and "unknown object 'nothing'" in bad.text
    finally:
        monkeypatch.setenv(SCENES_ENV, "")
        use_scene_dirs([])
