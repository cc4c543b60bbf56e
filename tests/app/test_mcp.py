"""`metaskill mcp` with the `mcp` SDK's own client, over stdio and streamable HTTP, against a
running service (uvicorn in a thread, real workers): submit a goal, follow it to its end, read
the domain, its versions, PDDL and a diff."""

from __future__ import annotations

import asyncio
import json
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from typing import Any

import httpx
import pytest
import uvicorn
from mcp import ClientSession, StdioServerParameters
from mcp.client.stdio import stdio_client
from mcp.client.streamable_http import streamable_http_client

from app.main import create_app
from domains_store.settings import Settings
from tests.app.conftest import REPO, Workers, free_port, new_domain


@pytest.fixture(scope="module")
def service(settings: Settings) -> Iterator[tuple[str, Any]]:
    app = create_app(settings, reconciler=False)
    port = free_port()
    srv = uvicorn.Server(uvicorn.Config(app, host="127.0.0.1", port=port, log_level="warning"))
    thread = threading.Thread(target=srv.run, daemon=True)
    thread.start()
    for _ in range(200):
        if srv.started:
            break
        time.sleep(0.05)
    yield f"http://127.0.0.1:{port}", app.state.services
    srv.should_exit = True
    thread.join(10)


def _data(result: Any) -> Any:
    """A tool's answer: its structured content, else its text parsed as JSON if it is."""
    assert not result.isError, result.content
    if result.structuredContent is not None:
        data = result.structuredContent
        return data.get("result", data) if isinstance(data, dict) else data
    text = result.content[0].text
    try:
        return json.loads(text)
    except ValueError:
        return text


async def _session_flow(session: ClientSession, domain: str) -> None:
    await session.initialize()
    names = {t.name for t in (await session.list_tools()).tools}
    assert {
        "submit_goal",
        "submit_demonstration",
        "get_job",
        "cancel_job",
        "list_scenes",
        "list_domains",
        "list_versions",
        "get_pddl",
        "diff_versions",
    } <= names
    scenes = _data(await session.call_tool("list_scenes", {}))
    assert "pantry" in {s["name"] for s in scenes["scenes"]}
    job = _data(
        await session.call_tool(
            "submit_goal",
            {"scene": "pantry", "domain": domain, "goal": "(inside container1 cube1)"},
        )
    )
    done = _data(await session.call_tool("get_job", {"job_id": job["job_id"], "wait_s": 120}))
    assert done["status"] == "succeeded" and done["outcome"] == "learned", done
    assert done["version"] == 2
    domains = _data(await session.call_tool("list_domains", {}))
    assert domain in {d["name"] for d in domains}
    versions = _data(await session.call_tool("list_versions", {"domain": domain}))
    # newest first; the practice job the new version queued may have committed a third
    assert [v["number"] for v in versions][-2:] == [2, 1]
    pddl = _data(await session.call_tool("get_pddl", {"domain": domain}))
    assert "(:action" in pddl and "meta-action" in pddl
    diff = _data(
        await session.call_tool(
            "diff_versions", {"domain": domain, "from_version": 1, "to_version": 2}
        )
    )
    assert any(line.startswith("added meta-action") for line in diff["summary"])
    # a service error reaches the agent as the tool's error, in the service's words
    bad = await session.call_tool("get_pddl", {"domain": "no-such-domain"})
    assert bad.isError and "404" in bad.content[0].text


def test_an_agent_learns_a_goal_over_stdio(service, workers: Workers) -> None:  # type: ignore[no-untyped-def]
    base, services = service
    domain = new_domain(services, "mcp")
    params = StdioServerParameters(
        command=sys.executable, args=["-m", "metaskill", "mcp", "--url", base], cwd=str(REPO)
    )

    async def run() -> None:
        async with stdio_client(params) as (read, write), ClientSession(read, write) as session:
            await _session_flow(session, domain)

    asyncio.run(run())


def test_an_agent_learns_a_goal_over_http(service, workers: Workers) -> None:  # type: ignore[no-untyped-def]
    base, services = service
    domain = new_domain(services, "mcph")
    port = free_port()
    proc = subprocess.Popen(
        [sys.executable, "-m", "metaskill", "mcp", "--url", base, "--transport", "http",
         "--port", str(port)],
        cwd=REPO,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )  # fmt: skip
    try:
        for _ in range(100):
            try:
                httpx.get(f"http://127.0.0.1:{port}/mcp", timeout=1)
                break
            except httpx.HTTPError:
                time.sleep(0.2)

        async def run() -> None:
            url = f"http://127.0.0.1:{port}/mcp"
            async with (
                streamable_http_client(url) as (read, write, _),
                ClientSession(read, write) as session,
            ):
                await _session_flow(session, domain)

        asyncio.run(run())
    finally:
        proc.terminate()
        proc.wait(10)
