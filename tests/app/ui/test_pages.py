"""The web UI's pages with FastAPI's test client (SQLite and embedded Redis, or PostgreSQL and
Redis when DATABASE_URL/REDIS_URL are set): status codes and the right content, pagination of
a long timeline, job pictures, the labelled scene, the bench page, nothing loaded from
outside."""

from __future__ import annotations

import json
import re
import shutil
import uuid
from collections.abc import Iterator
from typing import Any

import pytest
from fastapi.testclient import TestClient

from app.main import create_app
from domains_store.db.models import DomainVersion, Job
from domains_store.db.store import commit_version, get_domain
from domains_store.serialize import kb_from_dict
from domains_store.settings import Settings
from domains_store.snapshots import job_picture, labels_path, project, scene_picture
from tests.app.conftest import REPO, new_domain
from workers.sim.png import write_png

KB_C1 = REPO / "tests" / "data" / "kb_after_c1.json"
SIM = "rearrangement"


@pytest.fixture(scope="module")
def ui_settings(settings: Settings, tmp_path_factory: pytest.TempPathFactory) -> Settings:
    """The session's database and Redis, with a data dir and a queue of this module's own: no
    worker takes the renders these tests ask for, nor draws over their pictures."""
    return settings.model_copy(
        update={
            "data_dir": tmp_path_factory.mktemp("ui-data"),
            "redis_prefix": f"{settings.redis_prefix}-ui",
        }
    )


@pytest.fixture(scope="module")
def client(ui_settings: Settings) -> Iterator[TestClient]:
    with TestClient(create_app(ui_settings, reconciler=False)) as c:
        yield c


def services(client: TestClient) -> Any:
    return client.app.state.services  # type: ignore[attr-defined]


@pytest.fixture(scope="module")
def learned(client: TestClient) -> str:
    """A simulated-scene domain whose v2 holds the meta-actions (c1) teaches."""
    svc = services(client)
    name = new_domain(svc, "uil", scene=SIM)
    kb = kb_from_dict(json.loads(KB_C1.read_text()))
    commit_version(svc.sessions, name, kb, base_number=1, message="demonstration (c1) (OD)")
    return name


def _job(client: TestClient, domain: str, scene: str = "pantry", **fields: Any) -> str:
    job_id = str(uuid.uuid4())
    row = {
        "id": job_id,
        "kind": "goal",
        "domain": domain,
        "scene": scene,
        "status": "queued",
        "request": {"goal": "(inside container1 cube1)", "method": "OFL", "budget_s": 60},
        "progress": {},
        **fields,
    }
    with services(client).sessions() as s:
        s.add(Job(**row))
        s.commit()
    return job_id


def test_root_sends_a_browser_to_the_ui(client: TestClient) -> None:
    r = client.get("/", follow_redirects=False)
    assert r.status_code == 307 and r.headers["location"] == "/ui/"
    assert "/ui/" not in client.get("/openapi.json").json()["paths"]  # pages are not the API


def test_index_lists_domains_and_recent_jobs(client: TestClient, learned: str) -> None:
    job = _job(client, learned, SIM)
    html = client.get("/ui/").text
    assert f'href="/ui/domains/{learned}"' in html
    assert f'href="/ui/jobs/{job}"' in html and "st-queued" in html
    assert 'href="/ui/submit"' in html


def test_domain_page_shows_the_head_meta_actions_and_the_timeline(
    client: TestClient, learned: str
) -> None:
    r = client.get(f"/ui/domains/{learned}")
    assert r.status_code == 200
    html = r.text
    # a card per learned meta-action: what it expands to, typed parameters, PDDL, positions
    assert 'id="meta-place-on-1"' in html and 'id="meta-place-inside-1"' in html
    assert "(place ?lid1 ?pos-1-1 ?grasp0 ?robot1)" in html
    assert "?lid1 - item-lid1-1" in html and "(in-hand ?lid1 ?robot1)" in html
    assert "learned for <code>(not (on container1 lid1)) (on table lid1)</code>" in html
    assert "pos-1-1 = (2.800, 0.324, 0.714)" in html
    assert "(:action place-on-1" in html  # its PDDL
    # the timeline: v2 is the head, made from v1; v1 can be restored
    rows = re.findall(r'<tr data-version="(\d+)"', html)
    assert rows == ["2", "1"]
    assert 'data-version="1">restore</button>' in html
    assert f'href="/ui/domains/{learned}/diff?from=1&amp;to=2"' in html
    assert f'href="/domains/{learned}/versions/2/pddl"' in html


def test_a_long_timeline_is_paged(client: TestClient) -> None:
    """1,000 versions: the page shows 50 at a time, newest first, with links between pages."""
    svc = services(client)
    name = new_domain(svc, "uip")
    with svc.sessions() as s:
        d = get_domain(s, name)
        first = s.query(DomainVersion).filter_by(domain_id=d.id, number=1).one()
        for n in range(2, 1001):
            s.add(
                DomainVersion(
                    domain_id=d.id,
                    number=n,
                    parent_number=n - 1,
                    kb=first.kb,
                    pddl=first.pddl,
                    content_hash=first.content_hash,
                    changes={"summary": []},
                    message="restored version 1" if n == 500 else f"step {n}",
                )
            )
        d.head_number = 1000
        s.commit()

    def versions(page: int | str) -> list[int]:
        html = client.get(f"/ui/domains/{name}", params={"page": page}).text
        return [int(v) for v in re.findall(r'<tr data-version="(\d+)"', html)]

    assert versions(1) == list(range(1000, 950, -1))
    page10 = client.get(f"/ui/domains/{name}", params={"page": 10}).text
    assert "page 10 of 20" in page10 and 'href="?page=11" rel="next"' in page10
    assert 'href="?page=9" rel="prev"' in page10
    assert versions(10) == list(range(550, 500, -1))
    assert versions(20) == list(range(50, 0, -1))
    assert versions(999) == list(range(50, 0, -1))  # past the end: the last page
    assert client.get(f"/ui/domains/{name}", params={"page": 0}).status_code == 422
    page11 = client.get(f"/ui/domains/{name}", params={"page": 11}).text
    assert 'class="mark m-restored">restored' in page11  # v500
    assert 'class="mark m-head">head' not in page11 and "m-initial" not in page11


def test_diff_page_shows_what_changed_side_by_side(client: TestClient, learned: str) -> None:
    r = client.get(f"/ui/domains/{learned}/diff", params={"from": 1, "to": 2})
    assert r.status_code == 200
    html = r.text
    assert '<li class="added">added meta-action place-on-1</li>' in html
    assert '<code class="add">place-inside-1</code>' in html
    assert "added position pos-1-1" in html
    added = re.findall(r'<td class="code added">([^<]*)</td>', html)
    removed = re.findall(r'<td class="code removed">([^<]*)</td>', html)
    assert any("(:action place-on-1" in line for line in added), added[:5]
    assert added and removed
    # without from/to: the head against its parent; the same rows
    assert client.get(f"/ui/domains/{learned}/diff").text.count("code added") == len(added)
    assert client.get(f"/ui/domains/{learned}/diff", params={"to": 9}).status_code == 404
    assert client.get(f"/ui/domains/{learned}/diff", params={"from": 0}).status_code == 422


def test_unknown_things_are_404_pages(client: TestClient) -> None:
    for path in (
        "/ui/domains/nowhere",
        "/ui/domains/Not-A-Name!",
        "/ui/jobs/0000",
        "/ui/scenes/atlantis",
        "/ui/domains/nowhere/diff",
        "/ui/bench?run=nothing",
    ):
        r = client.get(path)
        assert r.status_code == 404 and "<h1>Not found</h1>" in r.text, path


def test_job_page_of_a_queued_job(client: TestClient) -> None:
    domain = new_domain(services(client), "uiq")
    job = _job(client, domain)
    html = client.get(f"/ui/jobs/{job}").text
    assert f'data-job-id="{job}"' in html and 'data-budget="60"' in html
    assert "The outcome appears here when the job ends." in html
    assert 'id="cancel"' in html and "/ui/static/job.js" in html


def test_a_queued_job_says_when_no_worker_runs(
    client: TestClient, monkeypatch: pytest.MonkeyPatch
) -> None:
    import app.ui.pages as pages

    job = _job(client, new_domain(services(client), "uinw"))
    monkeypatch.setattr(pages, "workers_alive", lambda services: 0)
    html = client.get(f"/ui/jobs/{job}").text
    assert 'id="no-worker"' in html and "metaskill worker" in html
    monkeypatch.setattr(pages, "workers_alive", lambda services: 2)
    assert 'id="no-worker"' not in client.get(f"/ui/jobs/{job}").text


def test_job_page_of_a_learned_job(client: TestClient, learned: str) -> None:
    job = _job(
        client,
        learned,
        "pantry",
        status="succeeded",
        outcome="learned",
        base_version=1,
        result_version=2,
        result={
            "outcome": "learned",
            "message": "case C1, learned in phase demonstration",
            "plan": [["grasp", "lid1", "grasp0", "robot1"], ["place-on-1", "pos-1-1"]],
            "new_actions": ["place-on-1"],
            "checks": [{"goal": "(on table lid1)", "variant": "", "ok": True, "how": "executed"}],
            "metrics": {"time_s": 2.5, "iterations": 3},
            "version": 2,
        },
    )
    r = client.get(f"/ui/jobs/{job}/outcome")
    assert r.status_code == 200
    html = r.text
    assert 'data-finished="yes"' in html and "oc-learned" in html
    assert f'href="/ui/domains/{learned}/diff?from=1&amp;to=2" id="new-version-diff"' in html
    assert "<li>(grasp lid1 grasp0 robot1)</li>" in html
    assert "case C1, learned in phase demonstration" in html
    assert "time s 2.5 · iterations 3" in html
    assert "pantry is a physics-free scene" in html  # no pictures, said plainly
    assert (
        client.get(f"/jobs/{job}/snapshots/before.png")
        .json()["detail"]
        .endswith("the job's scene is physics-free: it has no camera, so no pictures")
    )


def test_job_pictures_are_served_with_their_labels(
    client: TestClient, ui_settings: Settings, learned: str
) -> None:
    job = _job(client, learned, SIM, status="running")
    assert "the job is running" in client.get(f"/jobs/{job}/snapshots/after.png").text
    before = job_picture(ui_settings.data_dir, job, "before")
    before.parent.mkdir(parents=True)
    write_png(before, 4, 3, bytes(36))
    # the camera of a real label file: identity view, a unit projection
    eye = [1.0, 0, 0, 0, 0, 1.0, 0, 0, 0, 0, 1.0, 0, 0, 0, 0, 1.0]
    labels_path(before).write_text(
        json.dumps(
            {
                "width": 4,
                "height": 3,
                "view": eye,
                "projection": eye,
                "objects": [{"name": "cube1", "kind": "object", "xyz": [0, 0, 0], "px": [2, 1.5]}],
            }
        )
    )
    labels_path(job_picture(ui_settings.data_dir, job, "after")).write_text(
        json.dumps({"reason": "the goal was not reached: there is no scene after it to show"})
    )
    r = client.get(f"/jobs/{job}/snapshots/before.png")
    assert r.status_code == 200 and r.headers["content-type"] == "image/png"
    after = client.get(f"/jobs/{job}/snapshots/after.png")
    assert after.status_code == 404 and "the goal was not reached" in after.text
    assert client.get(f"/jobs/{job}/snapshots/during.png").status_code == 422
    html = client.get(f"/ui/jobs/{job}").text
    assert f'src="/jobs/{job}/snapshots/before.png"' in html
    assert 'data-name="cube1" style="left: 50.0%; top: 50.0%"' in html
    assert "the goal was not reached: there is no scene after it to show" in html


def test_projection_of_a_point_in_front_and_behind() -> None:
    # looking down -z from the origin (OpenGL), a 90-degree frustum
    view = (1.0, 0, 0, 0, 0, 1.0, 0, 0, 0, 0, 1.0, 0, 0, 0, 0, 1.0)
    n, f = 0.1, 10.0
    proj = (
        1.0,
        0,
        0,
        0,
        0,
        1.0,
        0,
        0,
        0,
        0,
        -(f + n) / (f - n),
        -1.0,
        0,
        0,
        -2 * f * n / (f - n),
        0,
    )
    assert project(view, proj, (0.0, 0.0, -1.0), 200, 100) == (100.0, 50.0)
    u, v = project(view, proj, (0.5, 0.5, -1.0), 200, 100) or (0, 0)
    assert (u, v) == (150.0, 25.0)  # right and up: rows count from the top
    assert project(view, proj, (0.0, 0.0, 1.0), 200, 100) is None


def test_scene_pages(client: TestClient, ui_settings: Settings) -> None:
    pantry = client.get("/ui/scenes/pantry").text
    assert "A physics-free scene has no camera, so no picture" in pantry
    assert '<tr data-object="cube1"><td class="mono">cube1</td>' in pantry
    png = scene_picture(ui_settings.data_dir, SIM)
    png.unlink(missing_ok=True)
    labels_path(png).unlink(missing_ok=True)
    # not rendered: the page says so, and its picture part answers 202 until a worker drew it
    html = client.get(f"/ui/scenes/{SIM}").text
    assert 'data-state="rendering"' in html and "rendering…" in html
    assert client.get(f"/ui/scenes/{SIM}/picture").status_code == 202
    api = client.get(f"/scenes/{SIM}/snapshot.png")
    assert api.status_code == 202 and api.headers["retry-after"] == "2"
    assert "rendering" in api.json()["detail"]
    # rendered: names where the worker put them; the head's learned positions placed with
    # the picture's camera (here one that shows x and y in [-4, 4] across the picture)
    png.parent.mkdir(parents=True, exist_ok=True)
    eye = [1.0, 0, 0, 0, 0, 1.0, 0, 0, 0, 0, 1.0, 0, 0, 0, 0, 1.0]
    quarter = [0.25, 0, 0, 0, 0, 0.25, 0, 0, 0, 0, 1.0, 0, 0, 0, 0, 1.0]
    labels_path(png).write_text(
        json.dumps(
            {
                "width": 800,
                "height": 600,
                "view": eye,
                "projection": quarter,
                "objects": [
                    {"name": "cube1", "kind": "object", "xyz": [0, 0, 0.7], "px": [400, 300]},
                    {"name": "origin", "kind": "position", "xyz": [0, 0, 0], "px": [400, 300]},
                ],
            }
        )
    )
    write_png(png, 8, 6, bytes(8 * 6 * 3))
    svc = services(client)
    assert client.post("/domains", json={"name": SIM, "scene": SIM}).status_code in (201, 409)
    with svc.sessions() as s:
        head = get_domain(s, SIM).head_number
    kb = kb_from_dict(json.loads(KB_C1.read_text()))
    commit_version(svc.sessions, SIM, kb, base_number=head, message="for the scene page")
    r = client.get(f"/ui/scenes/{SIM}/picture")
    assert r.status_code == 200
    html = r.text
    assert 'data-name="cube1" style="left: 50.0%; top: 50.0%"' in html
    # pos-1-1 is at (2.8001, 0.3244): 0.25 x -> 85.0 %, 0.25 y -> 45.95 % from the top
    assert 'class="label k-learned" data-name="pos-1-1" style="left: 85.0%; top: 45.95%"' in html
    page = client.get(f"/ui/scenes/{SIM}").text
    assert 'data-state="ready"' in page and "learned positions of the default domain" in page


def test_submit_page_offers_what_the_scene_knows(client: TestClient) -> None:
    html = client.get("/ui/submit", params={"scenario": "c1", "kind": "demonstration"}).text
    found = re.search(r'id="catalog">(.*?)</script>', html, re.S)
    assert found
    data = json.loads(found.group(1))
    sim = data["scenes"][SIM]
    place = next(s for s in sim["skills"] if s["name"] == "place")
    assert [p["name"] for p in place["parameters"]] == ["obj", "pos", "gid", "rob"]
    assert "cube1" in sim["fits"]["item-loose"] and "table" not in sim["fits"]["item-loose"]
    assert sim["fits"]["robot"] == ["robot1"]
    assert {v["name"] for v in sim["variants"]} == {"d-cube", "d-duck"}
    c1 = next(s for s in data["scenarios"] if s["id"] == "c1")
    assert c1["sequence"] == ["place", "place"] and c1["parameters"][0] == {"obj": "lid1"}
    assert "OD" in data["methods"] and data["default_method"] == "OFL"
    found = re.search(r'id="chosen">(.*?)</script>', html)
    assert found
    chosen = json.loads(found.group(1))
    assert chosen == {"scene": None, "scenario": "c1", "kind": "demonstration", "domain": None}
    assert client.get("/ui/submit", params={"scene": "Bad!"}).status_code == 422


def test_bench_page(client: TestClient, ui_settings: Settings) -> None:
    root = ui_settings.data_dir / "bench"
    shutil.rmtree(root, ignore_errors=True)
    html = client.get("/ui/bench").text
    assert "No <code>bench explore</code> run in the data dir yet" in html
    run = root / "paper" / "grid"
    run.mkdir(parents=True)
    for name in ("table.md", "figure.png", "results.jsonl"):
        shutil.copy(REPO / "docs" / "bench" / name, run / name)
    html = client.get("/ui/bench").text
    assert "Run <b>paper/grid</b>" in html and "<td>c1</td><td>OD</td><td>10/10</td>" in html
    assert 'src="/ui/bench/figure.png?run=paper/grid"' in html
    assert (
        client.get("/ui/bench/figure.png", params={"run": "paper/grid"}).content[:4] == b"\x89PNG"
    )
    for bad in ("../../etc", "paper", "/etc/passwd"):
        assert client.get("/ui/bench/figure.png", params={"run": bad}).status_code == 404


def _pages(learned: str, job: str) -> list[str]:
    return [
        "/ui/",
        f"/ui/domains/{learned}",
        f"/ui/domains/{learned}/diff",
        f"/ui/jobs/{job}",
        "/ui/submit",
        "/ui/scenes/pantry",
        f"/ui/scenes/{SIM}",
        "/ui/bench",
    ]


def test_pages_load_nothing_from_outside(client: TestClient, learned: str) -> None:
    job = _job(client, learned)
    seen: set[str] = set()
    for path in _pages(learned, job):
        r = client.get(path)
        assert r.status_code == 200 and r.headers["content-type"].startswith("text/html"), path
        html = r.text
        assert "http://" not in html and "https://" not in html and "//cdn" not in html, path
        for ref in re.findall(r'(?:src|href)="([^"]+)"', html):
            assert ref.startswith(("/", "?", "#")), (path, ref)
            if ref.startswith("/ui/static/") and ref not in seen:
                seen.add(ref)
                assert client.get(ref).status_code == 200, ref
    assert {"/ui/static/ui.js", "/ui/static/ui.css", "/ui/static/job.js"} <= seen


def test_the_ui_never_imports_the_workers(ui_settings: Settings, learned: str) -> None:
    """Pages render from the database and scene data: neither the workers nor PyBullet load."""
    import subprocess
    import sys

    from tests.app.conftest import settings_env

    code = f"""
import sys
from fastapi.testclient import TestClient
from app.main import create_app
with TestClient(create_app(reconciler=False)) as c:
    for path in ("/ui/", "/ui/domains/{learned}", "/ui/domains/{learned}/diff", "/ui/submit",
                 "/ui/scenes/{SIM}", "/ui/scenes/pantry", "/ui/bench"):
        assert c.get(path).status_code == 200, path
print(sorted(m for m in sys.modules if m.split(".")[0] in ("workers", "pybullet")))
"""
    out = subprocess.run(
        [sys.executable, "-c", code],
        env=settings_env(ui_settings),
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert out.returncode == 0, out.stderr
    assert json.loads(out.stdout.strip().splitlines()[-1].replace("'", '"')) == []


def test_a_token_server_marks_its_pages(ui_settings: Settings) -> None:
    from pydantic import SecretStr

    from app.main import create_app

    token = ui_settings.model_copy(update={"api_token": SecretStr("t0k")})
    app = create_app(token, reconciler=False)
    with TestClient(app) as c:
        html = c.get("/ui/").text
        # reads are open with only a write token: the page shows, with a way to sign in
        assert 'id="sign-in"' in html and "/ui/login?next=/ui/" in html
        assert "t0k" not in html and 'name="csrf-token"' not in html
        # changes need a user, as over the API
        assert c.post("/domains/pantry/restore", json={"version": 1}).status_code == 401
        signed = c.post("/ui/login", data={"token": "t0k", "next": "/ui/"}, follow_redirects=False)
        assert signed.status_code == 303 and signed.headers["location"] == "/ui/"
        html = c.get("/ui/").text
        assert 'name="csrf-token"' in html and "api" in html and 'id="sign-in"' not in html


def test_the_services_own_jobs_and_a_versions_soundness_show(
    client: TestClient, learned: str
) -> None:
    from domains_store.db.evidence import add_soundness

    svc = services(client)
    report = {
        "sampled": 6,
        "planned": 2,
        "plans": 7,
        "executed_ok": 6,
        "sound": False,
        "by_planner": {"fast-downward": {"planned": 2, "executed_ok": 2}},
        "failures": [
            {"goal": "(inside container2 lego)", "planner": "fd-shuffled", "message": "x"}
        ],
        "goals": [],
    }
    certify = _job(
        client,
        learned,
        scene=SIM,
        kind="certify",
        status="succeeded",
        outcome="certified",
        request={"version": 2, "samples": 6, "goal": ""},
        result={"outcome": "certified", "message": "version 2: 6 of 7 plans", "soundness": report},
    )
    practice = _job(
        client,
        learned,
        scene=SIM,
        kind="practice",
        status="succeeded",
        outcome="practised",
        request={"version": 2, "actions": ["place-inside-1"], "budget_s": 5, "goal": ""},
        result={"outcome": "practised", "message": "practised place-inside-1: lego ok"},
    )
    with svc.sessions() as s:
        add_soundness(s, get_domain(s, learned), 2, certify, report)
        s.commit()
    for job_id, said in ((certify, "6 of 7 plans"), (practice, "practised place-inside-1")):
        page = client.get(f"/ui/jobs/{job_id}")
        assert page.status_code == 200, page.text
        assert said in page.text
    index = client.get(f"/ui/domains/{learned}").text
    assert "1 of 7 plans failed" in index, "the timeline shows the figure"
    assert "certify v2" in index and "practise place-inside-1" in index, "the jobs are listed"
    diff = client.get(f"/ui/domains/{learned}/diff", params={"from": 1, "to": 2}).text
    assert "1 of 7 plans failed" in diff and "not certified" in diff
    jobs = client.get("/jobs", params={"domain": learned, "kind": "practice"}).json()
    assert [j["id"] for j in jobs["items"]] == [practice]


def test_the_scene_upload_page_offers_the_shipped_bundles(client: TestClient) -> None:
    html = client.get("/ui/scene-upload").text
    assert 'id="upload-form"' in html and "/ui/static/scene_upload.js" in html
    assert (
        'href="/scenes/workshop/bundle"' in html and 'href="/scenes/rearrangement/bundle"' in html
    )
    scene = client.get("/ui/scenes/workshop").text
    assert 'id="upload-scene"' in scene and 'id="bundle-link"' in scene
