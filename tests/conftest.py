"""Shared test data: the project's own PDDL domains (tests/pddl) and the optional IPC domains.

The IPC benchmark domains are not part of the repository. They are looked for in
`METASKILL_IPC_DIR`, else in `../shared/data/ipc` next to the repository (or the working
directory); tests that need them are skipped, saying why, when they are not found.
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
#: the project's own test domains, one folder each with domain.pddl and instance-N.pddl
OWN = REPO / "tests" / "pddl"
OWN_DOMAINS = sorted(p.name for p in OWN.iterdir() if (p / "domain.pddl").exists())


def _find_ipc() -> tuple[Path | None, str]:
    """The IPC folder, or None and why it was not found."""
    env = os.environ.get("METASKILL_IPC_DIR")
    if env:
        path = Path(env).expanduser()
        if path.is_dir():
            return path, ""
        return None, f"METASKILL_IPC_DIR={env} is not a folder"
    for base in (REPO, Path.cwd()):
        cand = base.parent / "shared" / "data" / "ipc"
        if cand.is_dir():
            return cand, ""
    return None, (
        "IPC domains not found (optional data): set METASKILL_IPC_DIR or put them in "
        "../shared/data/ipc"
    )


IPC, IPC_MISSING = _find_ipc()
#: skip a test that reads the IPC domains when they are not there
needs_ipc = pytest.mark.skipif(IPC is None, reason=IPC_MISSING)
#: the IPC domain names, as parameters (one skipped placeholder when there are none)
IPC_DOMAINS = (
    sorted(p.name for p in IPC.iterdir() if (p / "domain.pddl").exists())
    if IPC is not None
    else [pytest.param("ipc", marks=needs_ipc)]
)


def domain_dir(name: str) -> Path:
    """The folder of test domain `name`: an own one, else an IPC one (skipped if absent)."""
    if (OWN / name / "domain.pddl").exists():
        return OWN / name
    if IPC is None:
        pytest.skip(IPC_MISSING)
    return IPC / name


@pytest.fixture(scope="session")
def ipc() -> Path:
    if IPC is None:
        pytest.skip(IPC_MISSING)
    return IPC
