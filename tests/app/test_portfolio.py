"""A portfolio: one goal explored by several jobs at once (seeds seed, seed+1, ...); the first
verified extension is committed, the others stop and commit nothing."""

from __future__ import annotations

from fastapi.testclient import TestClient
from sqlalchemy import func, select

from domains_store.db.models import DomainVersion
from tests.app.conftest import Workers, new_domain, wait_job

GOAL = {"scene": "pantry", "goal": "(inside container1 cube1)", "budget_s": 60, "method": "OFL"}


def test_a_portfolio_commits_once_and_stops_the_rest(client: TestClient, workers: Workers) -> None:
    services = client.app.state.services  # type: ignore[attr-defined]
    domain = new_domain(services, "pf")
    extra = workers.start()  # two workers: two members run at once
    try:
        r = client.post("/goals", json={**GOAL, "domain": domain, "portfolio": 3, "seed": 5})
        assert r.status_code == 202, r.text
        members = r.json()["portfolio"]
        assert len(members) == 3 and members[0] == r.json()["job_id"]
        jobs = [wait_job(client, m, timeout=120) for m in members]
    finally:
        workers.kill(extra)
    # each member knows the others and runs its own seed
    assert [j["request"]["seed"] for j in jobs] == [5, 6, 7]
    assert all(j["request"]["portfolio"]["members"] == members for j in jobs)
    learned = [j for j in jobs if j["outcome"] == "learned"]
    assert len(learned) == 1, [(j["status"], j["outcome"], j["result"]) for j in jobs]
    winner = learned[0]["id"]
    for j in jobs:
        if j["id"] == winner:
            continue
        assert j["status"] == "cancelled" and j["outcome"] == "cancelled", j
        said = (j["result"] or {}).get("message", "") + str(j.get("cancelled_by") or "")
        assert "portfolio" in said, j
    # one version from the whole portfolio
    with services.sessions() as s:
        made = s.scalar(
            select(func.count()).select_from(DomainVersion).where(DomainVersion.job_id.in_(members))
        )
    assert made == 1
    # the job page lists the members and the one that committed
    html = client.get(f"/ui/jobs/{members[-1]}").text
    assert 'id="portfolio"' in html and "committed first" in html
    assert all(m[:8] in html for m in members)


def test_a_portfolio_is_checked_like_its_goal(client: TestClient) -> None:
    too_many = client.post("/goals", json={**GOAL, "portfolio": 9})
    assert too_many.status_code == 422 and "portfolio" in too_many.text
    overflow = client.post("/goals", json={**GOAL, "portfolio": 2, "seed": 2**31 - 1})
    assert overflow.status_code == 422 and "seed" in overflow.text
    alone = client.post("/goals", json={**GOAL, "portfolio": 1})
    assert alone.status_code == 202 and "portfolio" not in alone.json()
    job = client.get(f"/jobs/{alone.json()['job_id']}").json()
    assert job["request"]["portfolio"] is None
    client.post(f"/jobs/{alone.json()['job_id']}/cancel")
