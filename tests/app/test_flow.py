"""The whole flow through HTTP with real `metaskill worker` processes on the physics-free
pantry scene: jobs, results, events, cancel, and a worker killed mid-job."""

from __future__ import annotations

import json
import time

from fastapi.testclient import TestClient

from tests.app.conftest import Workers, new_domain, wait_for, wait_job

#: A goal the damaged initial domain cannot reach: put-in does not say the item ends inside.
HARD = "(inside container1 cube1)"
#: The large variant takes seconds to ground and plan: long enough to kill or cancel a job.
LARGE_GOAL = "(and (on-shelf lid3) (holding item7))"


def submit(client: TestClient, path: str = "/goals", **body: object) -> str:
    r = client.post(path, json={"scene": "pantry", **body})
    assert r.status_code == 202, r.text
    data = r.json()
    assert data["status_url"] == f"/jobs/{data['job_id']}"
    return str(data["job_id"])


def versions(client: TestClient, domain: str) -> int:
    return int(client.get(f"/domains/{domain}").json()["versions"])


def test_goal_solved_by_planning(client: TestClient, workers: Workers) -> None:
    domain = new_domain(client.app.state.services, "plan")
    job_id = submit(client, domain=domain, goal="(and (on-shelf lid1) (holding cube2))")
    job = wait_job(client, job_id)
    assert job["status"] == "succeeded", job
    res = job["result"]
    assert res["outcome"] == "solved_by_planning" and res["version"] == 1
    assert res["plan"][-1] == ["grasp", "cube2"]
    assert job["result_version"] is None and job["base_version"] == 1
    assert versions(client, domain) == 1  # no new version
    events = client.get(f"/jobs/{job_id}/events").text
    for kind in ("event: status", "event: phase", "event: result", "event: end"):
        assert kind in events
    # Replaying after the last seen id gives only what came later.
    last = events.strip().split("\n\n")[-1]
    last_id = int(last.split("\n")[0].removeprefix("id: "))
    tail = client.get(f"/jobs/{job_id}/events", headers={"Last-Event-ID": str(last_id - 1)}).text
    assert tail.count("id: ") == 1 and "event: end" in tail


def test_demonstration_job_runs(client: TestClient, workers: Workers) -> None:
    domain = new_domain(client.app.state.services, "demo")
    job_id = submit(
        client,
        "/demonstrations",
        domain=domain,
        goal="(holding cube1)",
        sequence=["grasp"],
        parameters=[{"obj": "cube1"}],
    )
    job = wait_job(client, job_id)
    assert job["kind"] == "demonstration" and job["status"] == "succeeded", job
    assert job["result"]["outcome"] == "solved_by_planning"


def test_goal_extends_then_is_solved_by_planning(client: TestClient, workers: Workers) -> None:
    domain = new_domain(client.app.state.services, "ext")
    job_id = submit(client, domain=domain, goal=HARD, budget_s=120)
    # Follow the job live over Server-Sent Events until it ends.
    kinds, last = [], {}
    with client.stream("GET", f"/jobs/{job_id}/events") as stream:
        assert stream.headers["content-type"].startswith("text/event-stream")
        for line in stream.iter_lines():
            if line.startswith("event: "):
                kinds.append(line.removeprefix("event: "))
            elif line.startswith("data: "):
                last = json.loads(line.removeprefix("data: "))
    assert kinds[0] == "status" and kinds[-1] == "end", kinds
    assert "exploring" in kinds or "phase" in kinds
    assert last["status"] == "succeeded" and last["result"]["outcome"] == "learned", last
    job = wait_job(client, job_id, 180)
    assert job["status"] == "succeeded", job
    assert job["outcome"] == job["result"]["outcome"] == "learned" and job["result_version"] == 2
    assert job["progress"]["status"] == "succeeded", "the last summary says how it ended"
    checks = job["result"]["checks"]
    assert checks and checks[0]["goal"] == HARD and checks[0]["ok"], checks
    # the result event carries the new version, as the end event does
    events = client.get(f"/jobs/{job_id}/events").text
    results = [
        json.loads(block.split("data: ", 1)[1])
        for block in events.strip().split("\n\n")
        if "event: result" in block
    ]
    assert results and results[-1]["version"] == 2, results
    v2 = client.get(f"/domains/{domain}/versions/2").json()
    assert v2["job_id"] == job["id"] and v2["parent"] == 1
    assert v2["changes"]["meta_actions"]["added"]
    assert [g["goal"] for g in v2["kb"]["goals"]] == [[[True, "inside", "container1", "cube1"]]]
    again = wait_job(client, submit(client, domain=domain, goal=HARD, budget_s=120), 180)
    assert again["result"]["outcome"] == "solved_by_planning"
    # planning alone adds no version (a practice job after v2 may have added one of its own)
    made = client.get(f"/domains/{domain}/versions").json()["items"]
    assert again["id"] not in [v["job_id"] for v in made], made
    assert made[-1]["number"] == 1 and made[-2]["job_id"] == job_id
    found = client.get("/jobs", params={"domain": domain, "outcome": "learned"}).json()
    assert [j["id"] for j in found["items"]] == [job_id]


def test_a_goal_not_reached_fails_with_its_outcome(client: TestClient, workers: Workers) -> None:
    domain = new_domain(client.app.state.services, "fail")
    # no plan and no exploration can hold two things at once
    job_id = submit(client, domain=domain, goal="(and (holding cube1) (holding duck))", budget_s=2)
    job = wait_job(client, job_id, 120)
    assert job["status"] == "failed" and job["outcome"] == "not_learned", job
    assert job["result"]["outcome"] == "not_learned" and not job["result"]["reached"]
    assert job["error"], "a failed job says why"
    failed = client.get("/jobs", params={"domain": domain, "status": "failed"}).json()
    assert [j["id"] for j in failed["items"]] == [job_id]
    by_outcome = client.get("/jobs", params={"domain": domain, "outcome": "not_learned"}).json()
    assert [j["id"] for j in by_outcome["items"]] == [job_id]
    assert versions(client, domain) == 1


def test_demonstration_extends(client: TestClient, workers: Workers) -> None:
    domain = new_domain(client.app.state.services, "demox")
    job_id = submit(
        client,
        "/demonstrations",
        domain=domain,
        goal=HARD,
        budget_s=120,
        sequence=["open-lid", "place", "grasp", "put-in"],
        parameters=[{"l": "lid1"}, {"obj": "lid1"}, {"obj": "cube1"}, {"i": "cube1"}],
    )
    job = wait_job(client, job_id, 180)
    assert job["status"] == "succeeded" and job["result"]["outcome"] == "learned", job
    again = wait_job(client, submit(client, domain=domain, goal=HARD, budget_s=120), 180)
    assert again["result"]["outcome"] == "solved_by_planning"


def _idle_workers(client: TestClient) -> int:
    from rq import Worker

    queue = client.app.state.services.queue  # type: ignore[attr-defined]
    return sum(1 for w in Worker.all(queue=queue) if w.get_state() == "idle")


def test_two_jobs_from_the_same_head_both_land(client: TestClient, workers: Workers) -> None:
    extra = workers.start()  # two idle workers, so both jobs start from version 1 at once
    try:
        # two *idle* workers: a worker still busy with an earlier test's job, or one not yet
        # listening, would run both jobs one after the other (the second from version 2)
        wait_for(lambda: _idle_workers(client) >= 2, 60, what="2 idle workers")
        domain = new_domain(client.app.state.services, "two")
        a = submit(client, domain=domain, goal=HARD, budget_s=120)
        b = submit(client, domain=domain, goal="(inside container2 cube2)", budget_s=120)
        ja, jb = wait_job(client, a, 180), wait_job(client, b, 180)
        # Two idle workers take both from version 1 at once, but on a loaded machine one may
        # claim its job only after the other landed (from version 2): both orders must land.
        bases = sorted(j["base_version"] for j in (ja, jb))
        assert bases[0] == 1 and bases[1] in (1, 2), (ja, jb)
        assert ja["result"]["outcome"] == jb["result"]["outcome"] == "learned", (ja, jb)
        created = [j for j in (ja, jb) if j["result"]["new_version"]]
        head = client.get(f"/domains/{domain}").json()["head"]
        assert head == 1 + len(created)
        assert sorted(j["result_version"] for j in (ja, jb))[-1] == head
        if len(created) == 2 and bases == [1, 1]:  # the later one re-applied on the earlier
            later = max(created, key=lambda j: j["result_version"])
            assert later["result"]["rebased"] and later["result_version"] == 3
        kb = client.get(f"/domains/{domain}/versions/{head}").json()["kb"]
        names = {m["action"]["name"] for m in kb["domain"]["meta_actions"]}
        for j in (ja, jb):
            for n in j["result"]["new_actions"]:
                assert n in names, (n, names)
        # Both goals are now reached by planning alone.
        for goal in (HARD, "(inside container2 cube2)"):
            again = wait_job(client, submit(client, domain=domain, goal=goal), 120)
            assert again["result"]["outcome"] == "solved_by_planning", again
    finally:
        workers.kill(extra)
        workers.procs.remove(extra)


def _wait_running(client: TestClient, job_id: str) -> dict:
    return wait_for(
        lambda: (j := client.get(f"/jobs/{job_id}").json())["status"] == "running" and j,
        30,
        0.05,
        "job running",
    )


def test_worker_killed_mid_job(client: TestClient, workers: Workers) -> None:
    victim = workers.start()
    domain = new_domain(client.app.state.services, "kill")
    # Hold the other workers back: only the victim may take this job, so stop them first.
    others = [p for p in workers.procs if p is not victim]
    for p in others:
        workers.kill(p)
    workers.procs = [victim]
    job_id = submit(client, domain=domain, variant="large", goal=LARGE_GOAL, budget_s=60)
    _wait_running(client, job_id)
    time.sleep(0.3)
    workers.kill(victim)
    t0 = time.monotonic()
    job = wait_job(client, job_id, 20)
    elapsed = time.monotonic() - t0
    assert job["status"] == "failed" and "worker lost" in job["error"], job
    assert elapsed < 10, elapsed  # lost_after_s=2, reconcile every 0.3 s
    assert versions(client, domain) == 1  # nothing partial
    workers.start()
    nxt = wait_job(client, submit(client, domain=domain, goal="(holding cube1)"), 60)
    assert nxt["status"] == "succeeded"


def test_cancel_running_job_stops_it(client: TestClient, workers: Workers) -> None:
    if not any(p.poll() is None for p in workers.procs):
        workers.start()
    job_id = submit(
        client,
        domain=new_domain(client.app.state.services, "cancel"),
        variant="large",
        goal=LARGE_GOAL,
        budget_s=60,
    )
    _wait_running(client, job_id)
    r = client.post(f"/jobs/{job_id}/cancel")
    assert r.status_code == 202 and r.json()["cancel_requested"] is True
    t0 = time.monotonic()
    job = wait_job(client, job_id, 20)
    assert job["status"] == "cancelled", job
    assert time.monotonic() - t0 < 10  # grace 1 s, then the work horse is stopped
    assert "event: end" in client.get(f"/jobs/{job_id}/events").text
    # The worker survives a cancel and takes the next job.
    nxt = wait_job(
        client,
        submit(
            client, domain=new_domain(client.app.state.services, "after"), goal="(holding cube1)"
        ),
        60,
    )
    assert nxt["status"] == "succeeded"


def test_scenario_on_the_simulated_scene(client: TestClient, workers: Workers) -> None:
    """A row of the scenario table runs in PyBullet. The API read the scene's initial
    knowledge from its data (no simulator in the API) and stored it as version 1."""
    if not any(p.poll() is None for p in workers.procs):
        workers.start()
    domain = new_domain(client.app.state.services, "sim", "rearrangement")
    assert client.get(f"/domains/{domain}").json()["head"] == 1
    v1 = client.get(f"/domains/{domain}/versions/1").json()
    assert v1["message"] == "initial knowledge of scene rearrangement"
    bad = client.post(
        "/goals", json={"scene": "rearrangement", "domain": domain, "goal": "(on cupboard ghost)"}
    )
    assert bad.status_code == 422 and "ghost" in bad.text
    r = client.post("/goals", json={"scenario": "a", "domain": domain, "budget_s": 10})
    assert r.status_code == 202, r.text
    job = wait_job(client, r.json()["job_id"], 120)
    assert job["scene"] == "rearrangement" and job["base_version"] == 1, job
    # 10 s may or may not be enough to learn (a); the status says whether the goal was reached
    assert job["outcome"] in ("learned", "not_learned", "solved_by_planning"), job
    assert job["status"] == ("failed" if job["outcome"] == "not_learned" else "succeeded"), job


def test_goal_over_domain_constants_is_planned_by_a_worker(
    client: TestClient, workers: Workers
) -> None:
    """The rearrangement domain declares its robot and grasps as constants; the scene's
    objects do not list them, and the worker's plan uses them."""
    if not any(p.poll() is None for p in workers.procs):
        workers.start()
    domain = new_domain(client.app.state.services, "const", "rearrangement")
    r = client.post(
        "/goals",
        json={"scene": "rearrangement", "domain": domain, "goal": "(in-hand cube1 robot1)"},
    )
    assert r.status_code == 202, r.text
    job = wait_job(client, r.json()["job_id"], 120)
    assert job["status"] == "succeeded", job
    res = job["result"]
    assert res["outcome"] == "solved_by_planning", res
    assert res["plan"][-1][0] == "grasp" and "robot1" in res["plan"][-1], res["plan"]


def test_snapshot_of_the_simulated_scene_is_rendered_by_a_worker(
    client: TestClient, workers: Workers
) -> None:
    if not any(p.poll() is None for p in workers.procs):
        workers.start()
    first = client.get("/scenes/rearrangement/snapshot.png")
    if first.status_code != 200:  # not rendered yet: asked for, and says when to come back
        assert first.status_code == 202 and "rendering" in first.text, first.text
        assert first.headers["retry-after"] == "2"

    def ready() -> bytes | None:
        r = client.get("/scenes/rearrangement/snapshot.png")
        return r.content if r.status_code == 200 else None

    png = wait_for(ready, 60, 0.5, "snapshot")
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 1000
    scenes = {s["name"]: s for s in client.get("/scenarios").json()["scenes"]}
    assert scenes["rearrangement"]["snapshot_url"] == "/scenes/rearrangement/snapshot.png"
    assert client.get("/scenes/pantry/snapshot.png").status_code == 404


def test_mcts_baseline_job(client: TestClient, workers: Workers) -> None:
    """The MCTS baseline searches without extending the domain: no new version."""
    if not any(p.poll() is None for p in workers.procs):
        workers.start()
    domain = new_domain(client.app.state.services, "mcts")
    job = wait_job(client, submit(client, domain=domain, goal=HARD, method="MCTS", budget_s=20), 90)
    assert job["status"] == "succeeded", job
    assert job["result"]["outcome"] in ("reached_by_search", "not_learned"), job
    assert job["result_version"] is None and versions(client, domain) == 1


def test_a_new_version_is_certified_and_carries_its_evidence(
    client: TestClient, workers: Workers
) -> None:
    domain = new_domain(client.app.state.services, "cert")
    job = wait_job(client, submit(client, domain=domain, goal=HARD, budget_s=120), 180)
    assert job["outcome"] == "learned" and job["result_version"] == 2, job
    cert_id = job["result"]["certify_job"]
    assert cert_id, "a commit enqueues the new version's certification"
    cert = wait_job(client, cert_id, 180)
    assert cert["kind"] == "certify" and cert["status"] == "succeeded", cert
    assert cert["outcome"] == "certified" and cert["base_version"] == 2
    listed = client.get("/jobs", params={"domain": domain, "kind": "certify"}).json()
    assert [j["id"] for j in listed["items"]] == [cert_id]
    v2 = client.get(f"/domains/{domain}/versions/2").json()
    sound = v2["soundness"]
    assert sound is not None and sound["job_id"] == cert_id
    assert sound["sampled"] >= 2 and sound["planned"] >= 1
    assert sound["plans"] >= sound["planned"] and sound["executed_ok"] == sound["plans"]
    assert sound["sound"] and not sound["failures"]
    assert set(sound["by_planner"]) >= {"fast-downward", "fd-lama-first", "fd-astar-lmcut"}
    assert any(g["source"] == "recorded" for g in sound["goals"])
    # the learned actions carry the executions that verified them, with their jobs
    evidence = client.get(f"/domains/{domain}/versions/2/evidence").json()["actions"]
    assert evidence, "one entry per meta-action"
    name, first = next(iter(evidence.items()))
    assert first["ok"] >= 1 and first["failed"] == 0, first
    assert {e["job_id"] for e in first["executions"]} <= {job["id"], cert_id}
    # the UI shows the figure on the domain page and the timeline
    html = client.get(f"/ui/domains/{domain}").text
    assert sound_label(sound) in html and name in html and "reached its effects" in html
    # a version can be certified again on request (it needs the API token when one is set)
    again = client.post(f"/domains/{domain}/versions/2/certify")
    assert again.status_code == 202, again.text
    assert wait_job(client, again.json()["job_id"], 180)["outcome"] == "certified"
    assert client.post(f"/domains/{domain}/versions/9/certify").status_code == 404
    # version 1 (the initial knowledge) was never certified
    assert client.get(f"/domains/{domain}/versions/1").json()["soundness"] is None


def sound_label(sound: dict[str, object]) -> str:
    return f"sound: {sound['executed_ok']}/{sound['plans']} plans"


def test_a_plan_that_fails_refines_the_failing_action(client: TestClient, workers: Workers) -> None:
    """Case C2 in a later job: the stored version's learned action fails where it was never
    verified; nothing is learned (the search baseline), but the failure is kept as evidence and
    the action gets the precondition its use there lacked, as a new version the diff shows."""
    from dataclasses import replace

    from domains_store.db.store import commit_version
    from domains_store.model import Action, GoalRecord, MetaAction, MetaStep, Param, neg, pos
    from scenarios.knowledge import scene_kb

    services = client.app.state.services
    domain = new_domain(services, "refine")
    kb = scene_kb("pantry")
    # a put-in learned with the open container2: it claims the item ends inside, and says
    # nothing of a lid
    action = Action(
        "drop-in-1",
        (Param("?i", "item"), Param("?c", "container")),
        (pos("holding", "?i"),),
        (pos("inside", "?c", "?i"), pos("hand-empty"), neg("holding", "?i")),
    )
    meta = MetaAction(action, (MetaStep("put-in", (("?i", "?i"), ("?c", "?c"))),))
    kb2 = replace(
        kb,
        domain=kb.domain.with_meta_action(meta),
        goals=(GoalRecord((pos("inside", "container2", "cube1"),)),),
    )
    commit_version(services.sessions, domain, kb2, base_number=1, message="learned drop-in-1")
    # container1 is closed: the plan (grasp cube1) (drop-in-1 cube1 container1) fails
    # the search baseline learns nothing, whatever it reaches
    job_id = submit(client, domain=domain, goal=HARD, method="MCTS", budget_s=0.01)
    job = wait_job(client, job_id, 180)
    assert job["outcome"] in ("not_learned", "reached_by_search"), job
    refined = job["result"]["refined"]
    assert refined["actions"] == ["drop-in-1"] and refined["stored"], refined
    assert refined["version"] == 3
    v3 = client.get(f"/domains/{domain}/versions/3").json()
    assert v3["job_id"] == job["id"] and "refined drop-in-1" in v3["message"]
    diff = client.get(f"/domains/{domain}/diff", params={"from": 2, "to": 3}).json()
    assert (
        "changed meta-action drop-in-1: added precondition (not (closed ?c))"
        in (diff["changes"]["summary"])
    ), diff["changes"]
    # the failure is evidence on the action as version 2 defined it
    evidence = client.get(f"/domains/{domain}/versions/2/evidence").json()["actions"]
    failed = [e for e in evidence["drop-in-1"]["executions"] if not e["ok"]]
    assert failed and failed[0]["job_id"] == job["id"] and failed[0]["version"] == 2
    assert "put-in" in failed[0]["reason"]
    # the refined version no longer plans the failing plan: the goal is explored (C1), and
    # the UI's diff names the job that made v3
    page = client.get(f"/ui/domains/{domain}/diff", params={"from": 2, "to": 3}).text
    assert job["id"][:8] in page and "added precondition (not (closed ?c))" in page


def test_a_learned_action_is_practised_on_its_siblings(
    client: TestClient, workers: Workers
) -> None:
    domain = new_domain(client.app.state.services, "practice")
    job = wait_job(client, submit(client, domain=domain, goal=HARD, budget_s=120), 180)
    assert job["outcome"] == "learned", job
    practice_id = job["result"]["practice_job"]
    assert practice_id, "what a user's job learned is practised"
    practice = wait_job(client, practice_id, 240)
    assert practice["kind"] == "practice" and practice["status"] == "succeeded", practice
    assert practice["outcome"] == "practised"
    done = practice["result"]["practice"]["actions"]
    tried = [g for a in done for g in a["ok"] + a["failed"]]
    ok = [g for a in done for g in a["ok"]]
    assert tried and ok, done
    assert practice["result"]["message"].startswith("practised ")
    # what verified is one new version, named after what was practised, and planning alone
    # now reaches a sibling the user never asked for
    version = practice["result_version"]
    assert version == 3, practice
    v = client.get(f"/domains/{domain}/versions/{version}").json()
    assert v["message"].startswith("practised ") and v["job_id"] == practice_id
    again = wait_job(client, submit(client, domain=domain, goal=ok[0], budget_s=30), 120)
    assert again["outcome"] == "solved_by_planning", again
    # practice does not practise what practice kept
    assert "practice_job" not in practice["result"]
    # every sibling tried is recorded with how it went
    from sqlalchemy import select

    from domains_store.db.models import PracticeAttempt

    with client.app.state.services.sessions() as session:
        rows = session.scalars(
            select(PracticeAttempt).where(PracticeAttempt.job_id == practice_id)
        ).all()
    assert sorted(r.goal for r in rows if r.ok) == sorted(ok)
    listed = client.get("/jobs", params={"domain": domain, "kind": "practice"}).json()
    assert [j["id"] for j in listed["items"]] == [practice_id]
    bad = client.post(f"/domains/{domain}/versions/{version}/practice", json={"actions": ["x"]})
    assert bad.status_code == 422


def test_a_sibling_that_failed_is_not_practised_again(client: TestClient, workers: Workers) -> None:
    from dataclasses import replace

    from domains_store.db.evidence import action_definition
    from domains_store.db.models import PracticeAttempt
    from domains_store.db.store import commit_version
    from domains_store.model import (
        Action,
        GoalRecord,
        MetaAction,
        MetaStep,
        Param,
        TypeDef,
        neg,
        pos,
    )
    from scenarios.knowledge import scene_kb

    services = client.app.state.services
    domain = new_domain(services, "nopractice")
    kb = scene_kb("pantry")
    # learned for the cube into container1: its types fit those two alone
    action = Action(
        "put-inside-9",
        (Param("?i", "item-cube1-9"), Param("?c", "container-c1-9")),
        (pos("holding", "?i"), neg("closed", "?c")),
        (pos("inside", "?c", "?i"), pos("hand-empty"), neg("holding", "?i")),
    )
    meta = MetaAction(action, (MetaStep("put-in", (("?i", "?i"), ("?c", "?c"))),))
    domain_kb = kb.domain.with_types(
        (TypeDef("item-cube1-9", "item"), TypeDef("container-c1-9", "container"))
    ).with_meta_action(meta)
    learned = replace(
        kb, domain=domain_kb, goals=(GoalRecord((pos("inside", "container1", "cube1"),)),)
    )
    learned = learned.with_object_types("cube1", ["item-cube1-9"]).with_object_types(
        "container1", ["container-c1-9"]
    )
    commit_version(services.sessions, domain, learned, base_number=1, message="put-inside-9")
    gone = "(inside container2 duck)"
    with services.sessions() as session:
        session.add(
            PracticeAttempt(
                domain=domain,
                action="put-inside-9",
                definition=action_definition(domain_kb, "put-inside-9"),
                goal=gone,
                ok=False,
                job_id=None,
                version=2,
            )
        )
        session.commit()
    r = client.post(f"/domains/{domain}/versions/2/practice", json={"budget_s": 60})
    assert r.status_code == 202, r.text
    practice = wait_job(client, r.json()["job_id"], 240)
    (done,) = practice["result"]["practice"]["actions"]
    assert done["skipped"] == [gone], done
    assert gone not in done["ok"] + done["failed"]
    assert done["ok"], "the other siblings were practised"
