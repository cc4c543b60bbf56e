"""Test support: damaged test domains by name (tests/pddl, or IPC ones when present), fresh-process runs."""

from __future__ import annotations

import json
import os
import subprocess
import sys

from domains_store import Domain, KnowledgeBase, Literal, Problem
from tests.conftest import domain_dir
from workers.bench.damaged import damaged as damaged_domain
from workers.bench.damaged import remove_effect, remove_precondition
from workers.symbolic.world import SymbolicWorld

__all__ = ["damaged", "last_json_line_per_hashseed", "remove_effect", "remove_precondition"]


def damaged(
    name: str, instance: int, action: str, predicate: str, goal: str
) -> tuple[SymbolicWorld, KnowledgeBase, tuple[Literal, ...], Domain, Problem]:
    """`workers.bench.damaged.damaged` on test domain `name` (own, else IPC; skipped if absent)."""
    return damaged_domain(domain_dir(name), instance, action, predicate, goal)


def last_json_line_per_hashseed(
    script: str, hashseeds: tuple[str, ...], timeout: float
) -> list[dict[str, object]]:
    """Run `script` in a fresh interpreter per PYTHONHASHSEED; the JSON of each run's last line."""
    outs = []
    for hashseed in hashseeds:
        env = {**os.environ, "PYTHONHASHSEED": hashseed}
        proc = subprocess.run(
            [sys.executable, "-c", script],
            env=env,
            capture_output=True,
            text=True,
            timeout=timeout,
            check=True,
        )
        outs.append(json.loads(proc.stdout.strip().splitlines()[-1]))
    return outs
