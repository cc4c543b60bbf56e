"""The service's main operations as Model Context Protocol tools, for agents as clients.

`metaskill mcp` runs an MCP server (the `mcp` SDK's FastMCP, over stdio or streamable HTTP)
whose tools call a running metaskill service over its REST API (`--url`, with `--token` when
the service needs one): submit a goal or a demonstration, follow a job, cancel it, list the
scenes, the domains and their versions, read a version's PDDL and the diff of two. It holds no
state of its own and imports nothing of the service's code: what an agent may do is what the
token lets the API do.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

import httpx
from mcp.server.fastmcp import FastMCP

#: statuses after which a job changes no more
TERMINAL = ("succeeded", "failed", "cancelled")

INSTRUCTIONS = (
    "metaskill extends a mobile manipulator's symbolic skill set. Give it a goal in PDDL "
    "literals (submit_goal); it plans, and if no plan reaches the goal it explores in "
    "simulation and stores what it learned as a new version of the scene's domain. Follow the "
    "job with get_job (wait_s to wait for its end), then read what was learned with "
    "list_versions, get_pddl and diff_versions. list_scenes says what goals may name."
)


class ServiceError(RuntimeError):
    """The service answered with an error (its status and words)."""


#: a call of the service: (method, path, httpx request arguments) -> JSON or text
Call = Callable[..., Any]


def build_server(
    url: str, token: str | None = None, *, host: str = "127.0.0.1", port: int = 8765
) -> FastMCP:
    """An MCP server whose tools call the metaskill service at `url`."""
    server = FastMCP("metaskill", instructions=INSTRUCTIONS, host=host, port=port)
    call = service_caller(url, token)
    _add_goal_tools(server, call)
    _add_job_tools(server, call)
    _add_domain_tools(server, call)
    return server


def service_caller(url: str, token: str | None) -> Call:
    """`call(method, path, **kwargs)`: one request to the service at `url` (with `token` as
    its bearer token), answering the JSON or the text of the response; ServiceError with the
    status and the service's words if it answers with an error."""
    base = url.rstrip("/")
    headers = {"Authorization": f"Bearer {token}"} if token else {}

    def call(method: str, path: str, **kwargs: Any) -> Any:
        with httpx.Client(base_url=base, headers=headers, timeout=30) as client:
            r = client.request(method, path, **kwargs)
        if r.status_code >= 400:
            try:
                detail = r.json().get("detail", r.text)
            except ValueError:
                detail = r.text
            raise ServiceError(f"{method} {path}: {r.status_code} {detail}")
        if r.headers.get("content-type", "").startswith("application/json"):
            return r.json()
        return r.text

    return call


def _add_goal_tools(server: FastMCP, call: Call) -> None:
    """The tools that say what goals may name and submit them: list_scenes, submit_goal,
    submit_demonstration."""

    @server.tool()
    def list_scenes() -> dict[str, Any]:
        """The scenes a goal can be given in: per scene its kind, objects with their types,
        predicates and skills; and the scenario table (ids a..e with their goals)."""
        data = call("GET", "/scenarios")
        scenes = [
            {
                "name": s["name"],
                "kind": s.get("kind"),
                "description": s.get("description", ""),
                "objects": s.get("objects", {}),
                "predicates": s.get("predicates", []),
                "skills": s.get("skills", []),
            }
            for s in data.get("scenes", [])
        ]
        table = [
            {"id": r["id"], "goal": r["goal"], "title": r.get("title", "")}
            for r in data.get("scenarios", [])
        ]
        return {"scenes": scenes, "scenarios": table}

    @server.tool()
    def submit_goal(
        goal: str = "",
        scene: str = "",
        scenario: str = "",
        domain: str = "",
        method: str = "OFL",
        budget_s: float = 120.0,
        variant: str = "",
    ) -> dict[str, Any]:
        """Ask the robot to reach `goal` (PDDL literals, e.g. "(inside container1 cube1)") in
        `scene`, or a row of the scenario table (`scenario`: a, b, c1, ...). `domain` defaults
        to the scene's own; `budget_s` bounds the exploration. Returns the job id to follow."""
        body: dict[str, Any] = {"method": method, "budget_s": budget_s}
        for key, value in (
            ("goal", goal),
            ("scene", scene),
            ("scenario", scenario),
            ("domain", domain),
            ("variant", variant),
        ):
            if value:
                body[key] = value
        out: dict[str, Any] = call("POST", "/goals", json=body)
        return out

    @server.tool()
    def submit_demonstration(
        goal: str,
        sequence: list[str],
        parameters: list[dict[str, str]],
        scene: str,
        domain: str = "",
        budget_s: float = 120.0,
    ) -> dict[str, Any]:
        """Like submit_goal, with a demonstration of the key skills: `sequence` the skills in
        order (["place", "place"]), `parameters` one object of partial parameters per skill
        ([{"obj": "lid1"}, {"obj": "cube1"}])."""
        body: dict[str, Any] = {
            "goal": goal,
            "scene": scene,
            "sequence": sequence,
            "parameters": parameters,
            "budget_s": budget_s,
        }
        if domain:
            body["domain"] = domain
        out: dict[str, Any] = call("POST", "/demonstrations", json=body)
        return out


def _add_job_tools(server: FastMCP, call: Call) -> None:
    """The tools that follow and cancel a job: get_job, cancel_job."""

    @server.tool()
    def get_job(job_id: str, wait_s: float = 0.0) -> dict[str, Any]:
        """A job's status, outcome and result (message, plan, the version it stored); with
        `wait_s`, waits that long at most for the job to end."""
        deadline = time.monotonic() + max(0.0, min(wait_s, 3600.0))
        while True:
            job = call("GET", f"/jobs/{job_id}")
            if job["status"] in TERMINAL or time.monotonic() >= deadline:
                break
            time.sleep(0.5)
        result = job.get("result") or {}
        return {
            "id": job["id"],
            "kind": job["kind"],
            "domain": job["domain"],
            "status": job["status"],
            "outcome": job.get("outcome"),
            "message": result.get("message") or job.get("error") or "",
            "plan": result.get("plan", []),
            "version": job.get("result_version"),
            "progress": job.get("progress", {}),
        }

    @server.tool()
    def cancel_job(job_id: str) -> dict[str, Any]:
        """Cancel a queued or running job."""
        job = call("POST", f"/jobs/{job_id}/cancel")
        return {"id": job["id"], "status": job["status"]}


def _add_domain_tools(server: FastMCP, call: Call) -> None:
    """The tools that read what was learned: list_domains, list_versions, get_pddl,
    diff_versions."""

    @server.tool()
    def list_domains() -> list[dict[str, Any]]:
        """The domains (version histories of what the robot knows), with their head version."""
        return [
            {"name": d["name"], "scene": d["scene"], "head": d["head"], "versions": d["versions"]}
            for d in call("GET", "/domains", params={"limit": 200})["items"]
        ]

    @server.tool()
    def list_versions(domain: str, limit: int = 20) -> list[dict[str, Any]]:
        """The newest versions of `domain`: number, message, the job that made it."""
        page = call("GET", f"/domains/{domain}/versions", params={"limit": max(1, min(limit, 200))})
        return [
            {"number": v["number"], "message": v["message"], "job_id": v["job_id"]}
            for v in page["items"]
        ]

    @server.tool()
    def get_pddl(domain: str, version: int = 0) -> str:
        """Version `version` (0: the head) of `domain` as PDDL, with its learned meta-actions."""
        if version <= 0:
            version = int(call("GET", f"/domains/{domain}")["head"])
        text: str = call("GET", f"/domains/{domain}/versions/{version}/pddl")
        return text

    @server.tool()
    def diff_versions(domain: str, from_version: int, to_version: int) -> dict[str, Any]:
        """What changed in `domain` from one version to another: a summary in words and the
        unified diff of the PDDL."""
        d = call("GET", f"/domains/{domain}/diff", params={"from": from_version, "to": to_version})
        return {"summary": d["changes"].get("summary", []), "unified": d["unified"]}
