"""The web UI in a real headless Chromium against `metaskill serve` on the embedded default
(SQLite, embedded Redis, one real worker), with a token: submit the (c1) demonstration, watch
the job page reach `learned` live, open the new version's diff, restore version 1, see the
timeline grow. Every page is photographed (METASKILL_UI_SCREENSHOTS=docs/ui keeps them)."""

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

from tests.app.conftest import REPO, free_port, wait_for

SERVE = (sys.executable, "-m", "metaskill", "serve")
TOKEN = "ui-e2e-token"
SHOTS = os.environ.get("METASKILL_UI_SCREENSHOTS")


@pytest.fixture(scope="module")
def served(tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[str, Path]]:
    """`metaskill serve` from a clean data folder, with one worker and a token."""
    data = tmp_path_factory.mktemp("ui-serve") / "data"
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
    env.update({"PYTHONPATH": str(REPO), "METASKILL_API_TOKEN": TOKEN})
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
        yield base, data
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


def test_demonstration_learned_live_then_diff_and_restore(
    served: tuple[str, Path], browser: Any, tmp_path: Path
) -> None:
    base, _data = served
    page = browser.new_page(viewport={"width": 1280, "height": 900})
    errors: list[str] = []
    page.on("pageerror", lambda e: errors.append(str(e)))
    outside: list[str] = []
    page.on("request", lambda r: None if r.url.startswith(base) else outside.append(r.url))

    # the (c1) demonstration, from the scenario table: the form fills itself
    page.goto(f"{base}/ui/submit?scenario=c1&kind=demonstration")
    assert page.input_value("#f-goal") == "(inside container1 cube1)"
    assert page.input_value("#f-method") == "OD"
    skills = page.locator("#skills .skill")
    assert skills.count() == 2
    assert skills.nth(0).locator('select[data-param="obj"]').input_value() == "lid1"
    assert skills.nth(1).locator('select[data-param="obj"]').input_value() == "cube1"
    page.fill("#f-budget", "120")
    shoot(page, tmp_path, "submit")

    # without the token the API refuses; the token box opens and says so
    page.click("#submit-button")
    page.wait_for_selector('[data-error-for="_form"]:has-text("bearer token")')
    assert page.locator("#access").get_attribute("open") is not None
    page.fill("#token-input", TOKEN)
    page.click('#access-form button[type="submit"]')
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
    assert page.locator("#head").inner_text() == "v3"
    assert page.locator(".card.meta").count() == 0  # v1 has no meta-actions

    page.goto(f"{base}/ui/")
    assert page.locator(f'a[href="/ui/jobs/{job_id}"]').count() == 1
    shoot(page, tmp_path, "index")
    page.goto(f"{base}/ui/bench")
    assert page.locator("table.bench tbody tr").count() > 10
    page.wait_for_selector(".bench-figure img")
    shoot(page, tmp_path, "bench")

    assert not errors, errors
    assert not outside, outside  # nothing from outside the service
    page.close()
