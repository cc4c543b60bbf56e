"""`metaskill explore --portfolio K`: the same exploration in K processes with seeds seed,
seed+1, ...; the first that learns (or reaches the goal by planning) wins and the others are
stopped. Each member is the plain command in its own process, its result read as JSON."""

from __future__ import annotations

import json
import logging
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from metaskill.cli_common import emit, fail, say

log = logging.getLogger(__name__)

#: options of `explore` a member gets its own value of
_OWN = {"--portfolio": 1, "--seed": 1, "--out": 1, "--plan-out": 1, "--json": 0}


def member_argv(argv: list[str], seed: int, out: Path, plan_out: Path) -> list[str]:
    """The command line of one member: `argv` (this command's) without the options a member
    gets its own value of, then its seed, outputs and `--json`."""
    kept: list[str] = []
    skip = 0
    for arg in argv:
        if skip:
            skip -= 1
            continue
        name = arg.split("=", 1)[0]
        if name in _OWN:
            skip = _OWN[name] if "=" not in arg else 0
            continue
        kept.append(arg)
    return [*kept, "--seed", str(seed), "--out", str(out), "--plan-out", str(plan_out), "--json"]


def run_portfolio(
    argv: list[str],
    k: int,
    seed: int,
    out: Path | None,
    plan_out: Path | None,
    as_json: bool,
) -> int:
    """Run `k` members, wait for the first success, stop the rest; write the winner's
    knowledge and plan to `out` and `plan_out` and print its result (with the portfolio's);
    the exit code: 0 if a member succeeded, else 1."""
    work = Path(tempfile.mkdtemp(prefix="metaskill-portfolio-"))
    procs: list[tuple[int, subprocess.Popen[bytes], Path, Path, Path]] = []
    t0 = time.perf_counter()
    try:
        for i in range(k):
            kb, plan, res = work / f"{i}.json", work / f"{i}.plan", work / f"{i}.out"
            cmd = [sys.executable, "-m", "metaskill", *member_argv(argv, seed + i, kb, plan)]
            with res.open("wb") as fh, (work / f"{i}.err").open("wb") as err:
                p = subprocess.Popen(cmd, stdout=fh, stderr=err, start_new_session=True)
            procs.append((seed + i, p, kb, plan, res))
        winner: tuple[int, dict[str, Any], Path, Path] | None = None
        last: dict[str, Any] | None = None
        running = list(procs)
        while running and winner is None:
            time.sleep(0.05)
            for entry in list(running):
                s, p, kb, plan, res = entry
                if p.poll() is None:
                    continue
                running.remove(entry)
                try:
                    data = json.loads(res.read_text() or "{}")
                except ValueError:
                    data = {}
                last = data or last
                if p.returncode == 0 and data.get("success"):
                    winner = (s, data, kb, plan)
                    break
        for _s, p, *_ in procs:
            if p.poll() is None:
                os.killpg(p.pid, signal.SIGTERM)
        for _s, p, *_ in procs:
            try:
                p.wait(10)
            except subprocess.TimeoutExpired:
                os.killpg(p.pid, signal.SIGKILL)
                p.wait(5)
        if winner is None and all(p.returncode == 2 for _s, p, *_ in procs):
            # bad input: every member refused it the same way; say why, as the command does
            lines = (work / "0.err").read_text(errors="replace").strip().splitlines()
            fail(lines[-1].removeprefix("error: ") if lines else "the members refused the input")
        wall = round(time.perf_counter() - t0, 3)
        result = dict(winner[1] if winner is not None else (last or {"success": False}))
        result["portfolio"] = {
            "members": k,
            "seeds": [s for s, *_ in procs],
            "winner_seed": winner[0] if winner is not None else None,
            "wall_s": wall,
        }
        if winner is not None:
            if out is not None:
                shutil.copyfile(winner[2], out)
            if plan_out is not None and winner[3].exists():
                shutil.copyfile(winner[3], plan_out)
        if as_json:
            emit(result)
        else:
            who = f"seed {winner[0]}" if winner is not None else "no member"
            say(f"portfolio of {k}: {who} won in {wall} s")
            say(f"{result.get('status', 'failed')}: {result.get('message', '')}")
        return 0 if winner is not None else 1
    finally:
        for _s, p, *_ in procs:
            if p.poll() is None:
                os.killpg(p.pid, signal.SIGKILL)
        shutil.rmtree(work, ignore_errors=True)
