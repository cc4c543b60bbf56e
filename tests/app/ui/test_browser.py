"""The web UI in a real headless Chromium against `metaskill serve` on the embedded default
(SQLite, embedded Redis, one real worker), with a users file (an admin and a reader; reads are
closed): sign in, submit the (c1) demonstration, watch the job page reach `learned` live, open
the new version's diff, restore version 1, see the timeline grow and who did what, find the job
on the jobs page, sign out; the reader sees but cannot change. Every page is photographed
(METASKILL_UI_SCREENSHOTS=docs/ui keeps them)."""

from __future__ import annotations

import os
import re
import shutil
import signal
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import httpx
import pytest

from domains_store.users import Role, add_user
from tests.app.conftest import REPO, free_port, wait_for

SERVE = (sys.executable, "-m", "metaskill", "serve")
SHOTS = os.environ.get("METASKILL_UI_SCREENSHOTS")


@pytest.fixture(scope="module")
def served(tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[str, dict[str, str]]]:
    """`metaskill serve` from a clean data folder, with one worker and two users; the base
    address and the users' tokens by name."""
    data = tmp_path_factory.mktemp("ui-serve") / "data"
    users_file = data.parent / "users.toml"
    tokens = {
        "ada": add_user(users_file, "ada", Role.ADMIN),
        "rui": add_user(users_file, "rui", Role.READ),
    }
    bench = data / "bench" / "paper-grid"  # a bench run for the bench page
    bench.mkdir(parents=True)
    for name in ("table.md", "figure.png", "results.jsonl"):
        shutil.copy(REPO / "docs" / "bench" / name, bench / name)
    port = free_port()
    env = {
        k: v
        for k, v in os.environ.items()
        if k not in ("DATABASE_URL", "REDIS_URL") and not k.startswith("METASKILL_")
    }
    env.update({"PYTHONPATH": str(REPO), "METASKILL_USERS_FILE": str(users_file)})
    # the service's own jobs after a new version (certify, practice) would hold the one worker
    # while the second test waits for its job to start
    env.update({"METASKILL_CERTIFY_SAMPLES": "0", "METASKILL_PRACTICE_BUDGET_S": "0"})
    proc = subprocess.Popen(
        [*SERVE, "--port", str(port), "--data-dir", str(data), "--workers", "1"],
        env=env,
        cwd=REPO,
        start_new_session=True,
        stdout=subprocess.DEVNULL,
    )
    base = f"http://127.0.0.1:{port}"
    try:

        def healthy() -> bool:
            try:
                r = httpx.get(f"{base}/health", timeout=2)
            except httpx.HTTPError:
                return False
            return r.status_code == 200 and r.json()["workers"] >= 1

        wait_for(healthy, 60, 0.3, "serve /health with a worker")
        yield base, tokens
    finally:
        proc.send_signal(signal.SIGTERM)
        try:
            proc.wait(20)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(5)


def shoot(page: Any, folder: Path, name: str) -> None:
    """A full-page screenshot (kept in docs/ui/ when METASKILL_UI_SCREENSHOTS says so)."""
    path = folder / f"{name}.png"
    page.screenshot(path=str(path), full_page=True)
    assert path.stat().st_size > 10_000, name
    if SHOTS:
        target = REPO / SHOTS
        target.mkdir(parents=True, exist_ok=True)
        shutil.copy(path, target / path.name)


def sign_in(page: Any, token: str) -> None:
    """Fill the sign-in form a page was sent to; wait until it has gone on."""
    assert "/ui/login" in page.url
    page.fill("#login-token", token)
    page.click('form.login button[type="submit"]')
    page.wait_for_url(lambda url: "/ui/login" not in url)


def test_demonstration_learned_live_then_diff_and_restore(
    served: tuple[str, dict[str, str]], browser: Any, tmp_path: Path
) -> None:
    base, tokens = served
    page = browser.new_page(viewport={"width": 1280, "height": 900})
    errors: list[str] = []
    page.on("pageerror", lambda e: errors.append(str(e)))
    outside: list[str] = []
    page.on("request", lambda r: None if r.url.startswith(base) else outside.append(r.url))

    # reads are closed: the submit page sends the browser to sign in, and back after it
    page.goto(f"{base}/ui/submit?scenario=c1&kind=demonstration")
    page.wait_for_url(re.compile(r"/ui/login\?next="))
    page.fill("#login-token", "not-a-token")
    page.click('form.login button[type="submit"]')
    page.wait_for_selector("#login-error")
    assert "/ui/login" in page.url
    shoot(page, tmp_path, "login")
    sign_in(page, tokens["ada"])
    assert page.url.endswith("/ui/submit?scenario=c1&kind=demonstration"), page.url
    assert "ada" in page.locator("#access").inner_text()
    assert tokens["ada"] not in page.content()  # the session cookie, never the token

    # the (c1) demonstration, from the scenario table: the form fills itself
    assert page.input_value("#f-goal") == "(inside container1 cube1)"
    assert page.input_value("#f-method") == "OD"
    skills = page.locator("#skills .skill")
    assert skills.count() == 2
    assert skills.nth(0).locator('select[data-param="obj"]').input_value() == "lid1"
    assert skills.nth(1).locator('select[data-param="obj"]').input_value() == "cube1"
    page.fill("#f-budget", "120")
    shoot(page, tmp_path, "submit")

    # the API's 422s appear next to the field they name: a schema error, then a goal the
    # scene cannot mean (the robot is no container)
    page.fill("#f-seed", "-1")
    page.click("#submit-button")
    page.wait_for_selector('[data-error-for="seed"]:has-text("greater than or equal to 0")')
    page.fill("#f-seed", "0")
    page.fill("#f-goal", "(inside robot1 cube1)")
    page.click("#submit-button")
    page.wait_for_selector('[data-error-for="goal"]:has-text("object \'robot1\' is a robot")')
    assert page.locator('[data-error-for="seed"]').inner_text() == ""
    page.select_option("#f-scenario", "c1")  # the scenario's goal again
    assert page.input_value("#f-goal") == "(inside container1 cube1)"
    page.click("#submit-button")
    page.wait_for_url(re.compile(r"/ui/jobs/[0-9a-f-]+$"))
    job_id = page.url.rsplit("/", 1)[1]
    assert page.locator("#submitted-by").inner_text() == "ada"

    # the job page follows the job live: events arrive, the outcome is swapped in at the end
    page.wait_for_selector("#job-outcome .oc-learned", timeout=90_000)
    page.wait_for_selector('#outcome-body[data-finished="yes"]', timeout=10_000)
    assert page.locator("#job-status .badge").inner_text() == "succeeded"
    assert page.locator("#events tbody tr").count() > 5
    assert page.locator("#events tbody tr.ev-verification").count() >= 1
    assert page.locator("#stream-state").inner_text() == "finished"
    for which in ("before", "after"):  # pictures rendered by the worker, with names on them
        page.wait_for_selector(f"#picture-{which} img")
        assert page.locator(f'#picture-{which} .label[data-name="cube1"]').count() == 1
    page.wait_for_timeout(300)  # the pictures' names settle
    shoot(page, tmp_path, "job")

    # the scene page with the learned positions of the head (v2) as markers
    page.goto(f"{base}/ui/scenes/rearrangement")
    page.wait_for_selector('#scene-picture[data-state="ready"] img', timeout=60_000)
    assert page.locator('#scene-picture .label[data-name="container1"]').count() == 1
    assert page.locator("#scene-picture .label.k-learned").count() >= 1
    page.wait_for_timeout(300)
    shoot(page, tmp_path, "scene")

    # the new version's diff
    page.goto(f"{base}/ui/jobs/{job_id}")
    page.click("#new-version-diff")
    page.wait_for_url(re.compile(r"/diff\?from=1&to=2$"))
    assert page.locator("ul.summary li.added").count() >= 2
    assert page.locator("#pddl-diff td.added").count() > 10
    shoot(page, tmp_path, "diff")

    # restore version 1 from the timeline, confirming; the timeline grows by one
    page.goto(f"{base}/ui/domains/rearrangement")
    assert page.locator("#timeline tbody tr").count() == 2
    assert page.locator(".card.meta").count() >= 1
    shoot(page, tmp_path, "domain")
    asked: list[str] = []

    def accept(dialog: Any) -> None:
        asked.append(dialog.message)
        dialog.accept()

    page.once("dialog", accept)
    page.click('#timeline button.restore[data-version="1"]')
    page.wait_for_url(re.compile(r"restored=3$"))
    assert asked and "version 1" in asked[0]
    rows = page.locator("#timeline tbody tr")
    assert rows.count() == 3
    assert rows.nth(0).get_attribute("data-version") == "3"
    assert "restored version 1" in rows.nth(0).inner_text()
    # who did it: ada restored v3 and submitted the job that made v2
    assert rows.nth(0).locator(".made-by").inner_text() == "ada"
    assert rows.nth(1).locator(".made-by .who").inner_text() == "ada"
    assert page.locator("#head").inner_text() == "v3"
    assert page.locator(".card.meta").count() == 0  # v1 has no meta-actions

    page.goto(f"{base}/ui/")
    assert page.locator(f'a[href="/ui/jobs/{job_id}"]').count() == 1
    shoot(page, tmp_path, "index")
    page.goto(f"{base}/ui/bench")
    assert page.locator("table.bench tbody tr").count() > 10
    page.wait_for_selector(".bench-figure img")
    shoot(page, tmp_path, "bench")

    # the jobs page: every job, filtered; the demonstration is there with who sent it
    page.goto(f"{base}/ui/jobs")
    assert page.locator(f'a[href="/ui/jobs/{job_id}"]').count() == 1
    page.select_option("#filter-status", "succeeded")
    page.click('#job-filters button[type="submit"]')
    page.wait_for_url(re.compile(r"status=succeeded"))
    row = page.locator(f'tr:has(a[href="/ui/jobs/{job_id}"])')
    assert row.count() == 1 and "ada" in row.inner_text()
    page.select_option("#filter-status", "failed")
    page.click('#job-filters button[type="submit"]')
    page.wait_for_url(re.compile(r"status=failed"))
    assert page.locator(f'a[href="/ui/jobs/{job_id}"]').count() == 0
    shoot(page, tmp_path, "jobs")
    page.goto(f"{base}/ui/webhooks")  # an admin's page
    assert page.locator("h1").inner_text().lower().startswith("webhooks")

    # sign out: the pages ask for a sign-in again
    page.click("#sign-out button")
    page.wait_for_url(re.compile(r"/ui/login"))
    page.goto(f"{base}/ui/")
    page.wait_for_url(re.compile(r"/ui/login\?next="))

    # a reader sees everything, changes nothing, and is told why
    sign_in(page, tokens["rui"])
    assert "rui" in page.locator("#access").inner_text()
    page.goto(f"{base}/ui/domains/rearrangement")
    page.once("dialog", lambda d: d.accept())
    page.click('#timeline button.restore[data-version="2"]')
    page.wait_for_selector('#auth-state:has-text("role read")', timeout=10_000)
    assert page.locator("#timeline tbody tr").count() == 3  # nothing restored
    response = page.goto(f"{base}/ui/webhooks")
    assert response is not None and response.status == 403
    assert "role read" in page.content() and "admin" in page.content()
    shoot(page, tmp_path, "forbidden")

    assert not errors, errors
    assert not outside, outside  # nothing from outside the service
    page.close()


def test_a_running_job_shows_its_picture_and_is_cancelled_after_asking(
    served: tuple[str, dict[str, str]], browser: Any, tmp_path: Path
) -> None:
    base, tokens = served
    bearer = {"Authorization": f"Bearer {tokens['ada']}"}
    # a goal no plan reaches (cube1 in two containers at once): it runs until cancelled
    long_goal = {
        "scene": "rearrangement",
        "goal": "(inside container1 cube1) (inside container2 cube1)",
        "method": "OFL",
        "budget_s": 600,
    }
    r = httpx.post(f"{base}/goals", json=long_goal, headers=bearer, timeout=30)
    assert r.status_code == 202, r.text
    job_id = r.json()["job_id"]
    page = browser.new_page(viewport={"width": 1280, "height": 900})
    errors: list[str] = []
    page.on("pageerror", lambda e: errors.append(str(e)))
    page.goto(f"{base}/ui/jobs/{job_id}")
    sign_in(page, tokens["ada"])
    assert page.url.endswith(f"/ui/jobs/{job_id}")

    # the picture before appears while the job runs, not at its end
    page.wait_for_selector("#picture-before img", timeout=90_000)
    assert page.locator("#job-status .badge").inner_text() == "running"
    assert page.locator("#events tbody tr.ev-picture").count() == 1
    page.wait_for_function("document.getElementById('elapsed').textContent.endsWith(' s')")

    # cancel asks first; saying no changes nothing
    asked: list[str] = []

    def dismiss(dialog: Any) -> None:
        asked.append(dialog.message)
        dialog.dismiss()

    page.once("dialog", dismiss)
    page.click("#cancel")
    assert asked and job_id[:8] in asked[0]
    page.wait_for_timeout(500)
    assert httpx.get(f"{base}/jobs/{job_id}", headers=bearer).json()["status"] == "running"
    page.once("dialog", lambda d: d.accept())
    page.click("#cancel")
    page.wait_for_selector('#job-status .badge:has-text("cancelled")', timeout=60_000)
    assert page.locator("#job-outcome .badge").inner_text() == "cancelled"
    shoot(page, tmp_path, "cancelled")
    page.reload()
    assert page.locator("#cancelled-by").inner_text() == "ada"
    assert page.locator("#job-outcome .badge").inner_text() == "cancelled"

    # a job over in less than a second still shows how long it took
    quick = {"scene": "rearrangement", "goal": "(empty-hand robot1)", "budget_s": 30}
    r = httpx.post(f"{base}/goals", json=quick, headers=bearer, timeout=30)
    assert r.status_code == 202, r.text
    page.goto(f"{base}/ui/jobs/{r.json()['job_id']}")
    page.wait_for_selector("#job-outcome .oc-solved_by_planning", timeout=60_000)
    page.wait_for_function("document.getElementById('elapsed').textContent.endsWith(' s')")
    assert not errors, errors
    page.close()


def test_a_scene_bundle_is_uploaded_from_the_ui_and_pictured(
    served: tuple[str, dict[str, str]], browser: Any, tmp_path: Path
) -> None:
    from typer.testing import CliRunner

    from domains_store.scene_bundles import pack
    from metaskill.cli import app as cli

    base, tokens = served
    made = CliRunner().invoke(cli, ["scene", "new", "labroom", str(tmp_path / "src")])
    assert made.exit_code == 0, made.output
    bundle = tmp_path / "labroom.tar.gz"
    bundle.write_bytes(pack(tmp_path / "src" / "labroom"))
    broken = tmp_path / "broken.zip"
    broken.write_bytes(b"PK\x03\x04 not really a zip")
    page = browser.new_page(viewport={"width": 1280, "height": 900})
    errors: list[str] = []
    page.on("pageerror", lambda e: errors.append(str(e)))
    page.goto(f"{base}/ui/scenes/rearrangement")
    sign_in(page, tokens["ada"])
    page.click("#upload-scene")
    page.wait_for_url(re.compile(r"/ui/scene-upload$"))
    # a broken archive: the API's reason on the page, nothing added
    page.set_input_files("#bundle-file", str(broken))
    page.click("#upload-button")
    page.wait_for_selector('#upload-error:has-text("refused (400)")')
    assert "zip" in page.locator("#upload-error").inner_text()
    # the bundle: the new scene's page, its picture rendered by the worker, with names
    page.set_input_files("#bundle-file", str(bundle))
    page.click("#upload-button")
    page.wait_for_url(re.compile(r"/ui/scenes/labroom\?uploaded=1$"))
    assert page.locator("#uploaded").count() == 1
    page.wait_for_selector('#scene-picture[data-state="ready"] img', timeout=90_000)
    assert page.locator('#scene-picture .label[data-name="cube1"]').count() == 1
    shoot(page, tmp_path, "scene-upload")
    assert not errors, errors
    page.close()
