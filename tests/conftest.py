"""Shared fixtures: where the IPC data lives."""

from __future__ import annotations

from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]


def _ipc_dir() -> Path:
    for base in (REPO, Path.cwd()):
        cand = base.parent / "shared" / "data" / "ipc"
        if cand.exists():
            return cand
    raise RuntimeError("../shared/data/ipc not found next to the repository")


IPC = _ipc_dir()
IPC_DOMAINS = sorted(p.name for p in IPC.iterdir() if (p / "domain.pddl").exists())


@pytest.fixture(scope="session")
def ipc() -> Path:
    return IPC
