"""A real worker draws a simulated job's scene before it ran and after its plan (SQLite and an
embedded Redis, or PostgreSQL and Redis when DATABASE_URL/REDIS_URL are set); the job page
shows both with the objects' names."""

from __future__ import annotations

from fastapi.testclient import TestClient

from domains_store.settings import Settings
from domains_store.snapshots import WHICH, job_picture, read_labels
from tests.app.conftest import Workers, new_domain, wait_job


def test_a_learned_job_has_pictures_before_and_after(
    client: TestClient, workers: Workers, settings: Settings
) -> None:
    services = client.app.state.services  # type: ignore[attr-defined]
    domain = new_domain(services, "uipic", scene="rearrangement")
    r = client.post(
        "/demonstrations",
        json={"scenario": "c1", "domain": domain, "method": "OD", "budget_s": 120},
    )
    assert r.status_code == 202, r.text
    job_id = r.json()["job_id"]
    job = wait_job(client, job_id, 180)
    assert job["outcome"] == "learned", job
    pngs = {}
    for which in ("before", "after"):
        got = client.get(f"/jobs/{job_id}/snapshots/{which}.png")
        assert got.status_code == 200 and got.content[:8] == b"\x89PNG\r\n\x1a\n", which
        pngs[which] = got.content
    assert pngs["before"] != pngs["after"]
    # where the worker saw cube1: on the table before, inside container1 after the plan
    where = {}
    for which in WHICH:
        pic, why = read_labels(job_picture(settings.data_dir, job_id, which))
        assert pic is not None, why
        where[which] = {lab.name: lab.xyz for lab in pic.labels}
    container = where["after"]["container1"]
    assert abs(where["before"]["cube1"][0] - 2.5) < 0.05
    assert abs(where["after"]["cube1"][0] - container[0]) < 0.15
    assert abs(where["after"]["cube1"][1] - container[1]) < 0.1
    # the after picture names the learned positions the plan used, not every sampled place
    positions = {n for n, xyz in where["after"].items() if n.startswith(("pos-", "sample-"))}
    kb = client.get(f"/domains/{domain}/versions/{job['result_version']}").json()["kb"]
    assert positions and positions <= {name for name, _ in kb["positions"]}
    html = client.get(f"/ui/jobs/{job_id}").text
    for which in ("before", "after"):
        assert f'src="/jobs/{job_id}/snapshots/{which}.png"' in html
    assert html.count('data-name="cube1"') == 2
