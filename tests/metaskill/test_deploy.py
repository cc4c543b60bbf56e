"""docker-compose.yml and the Dockerfile: the services, health checks and volumes exist, and
every command they run is a command line our CLI accepts."""

from __future__ import annotations

import shlex
from pathlib import Path

import pytest
import yaml
from typer.testing import CliRunner

from metaskill.cli import app

REPO = Path(__file__).resolve().parents[2]
COMPOSE = yaml.safe_load((REPO / "docker-compose.yml").read_text())


def test_services_health_checks_and_volumes() -> None:
    services = COMPOSE["services"]
    assert set(services) == {"api", "worker", "redis", "postgres"}
    for name, svc in services.items():
        assert "healthcheck" in svc, name
    assert services["worker"]["deploy"]["replicas"] >= 1
    assert "ports" not in services["worker"]  # scalable: no fixed host port
    declared = set(COMPOSE["volumes"])
    for svc in services.values():
        for vol in svc.get("volumes", []):
            assert vol.split(":", 1)[0] in declared
    env = services["api"]["environment"]
    assert env["DATABASE_URL"].startswith("postgresql+psycopg://")
    assert env["REDIS_URL"].startswith("redis://redis:")
    assert services["worker"]["environment"] == env
    # no token, no API: `serve --host 0.0.0.0` refuses unless anonymous is asked for on purpose
    assert env["METASKILL_API_TOKEN"] == "${METASKILL_API_TOKEN:-}"
    assert env["METASKILL_ALLOW_ANONYMOUS"] == "${METASKILL_ALLOW_ANONYMOUS:-0}"
    assert "METASKILL_READ_TOKEN" in env
    command = services["api"]["command"]
    assert command[command.index("--host") + 1] == "0.0.0.0"
    assert services["worker"]["depends_on"]["api"]["condition"] == "service_healthy"


def _commands() -> list[list[str]]:
    cmds = [COMPOSE["services"][s]["command"] for s in ("api", "worker")]
    for line in (REPO / "Dockerfile").read_text().splitlines():
        if line.startswith("CMD "):
            cmds.append(yaml.safe_load(line[4:]))
    return cmds


@pytest.mark.parametrize("command", _commands(), ids=lambda c: shlex.join(c))
def test_commands_parse(command: list[str]) -> None:
    assert command[0] == "metaskill"
    # `--help` after the options: Click parses every option first and fails on unknown ones.
    result = CliRunner().invoke(app, [*command[1:], "--help"])
    assert result.exit_code == 0, result.output
