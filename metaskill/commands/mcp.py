"""`metaskill mcp`: the service's main operations as Model Context Protocol tools."""

from __future__ import annotations

from typing import Annotated

import typer

from metaskill.cli_common import fail

app = typer.Typer()


@app.command("mcp")
def mcp_cmd(
    url: Annotated[
        str, typer.Option(help="The metaskill service's address.", envvar="METASKILL_URL")
    ] = "http://127.0.0.1:8000",
    token: Annotated[
        str | None,
        typer.Option(
            help="Bearer token for the service (default: METASKILL_API_TOKEN).",
            envvar="METASKILL_API_TOKEN",
        ),
    ] = None,
    transport: Annotated[
        str, typer.Option(help="'stdio' (an agent starts it) or 'http' (streamable HTTP).")
    ] = "stdio",
    host: Annotated[str, typer.Option(help="With --transport http: where to listen.")] = (
        "127.0.0.1"
    ),
    port: Annotated[int, typer.Option(help="With --transport http: the port.")] = 8765,
) -> None:
    """Serve the metaskill service's main operations as MCP tools (submit a goal or a
    demonstration, follow and cancel a job, list scenes, domains and versions, read PDDL
    and diffs), calling the service at --url."""
    from metaskill.mcp_server import build_server

    if transport not in ("stdio", "http"):
        fail(f"unknown transport {transport!r}; use stdio or http")
    if not url.startswith(("http://", "https://")):
        fail(f"--url must be an http(s) address, not {url!r}")
    server = build_server(url, token, host=host, port=port)
    server.run("stdio" if transport == "stdio" else "streamable-http")
