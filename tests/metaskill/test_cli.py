"""The command line as a new user meets it, without PyBullet: help texts, human and JSON
output, quiet off a terminal and a live progress line on one, export to plain Fast Downward."""

from __future__ import annotations

import json
import os
import pty
import re
import select
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest
import typer
from typer.testing import CliRunner

from domains_store import parse_domain, parse_problem, render_domain
from metaskill.cli import app
from tests.workers.explore.helpers import remove_effect
from workers.planning.fast_downward import fast_downward_root
from workers.symbolic.world import SymbolicWorld

REPO = Path(__file__).resolve().parents[2]
SURVEY = REPO / "tests" / "pddl" / "survey"


def _commands() -> list[tuple[list[str], Any]]:
    """Every command of the CLI (typer's own click commands) with the words that invoke it."""
    out: list[tuple[list[str], Any]] = []

    def walk(cmd: Any, path: list[str]) -> None:
        out.append((path, cmd))
        for name, sub in getattr(cmd, "commands", {}).items():
            walk(sub, [*path, name])

    walk(typer.main.get_command(app), [])
    return out


def test_help_shows_flags_as_flags() -> None:
    for path, _ in _commands():
        res = CliRunner().invoke(app, [*path, "--help"], env={"COLUMNS": "200"})
        assert res.exit_code == 0, (path, res.output)
        assert "<bool>" not in res.output, path
    res = CliRunner().invoke(app, ["oracle", "--help"], env={"COLUMNS": "200"})
    assert re.search(r"--json\s+Print JSON", res.output), res.output


def test_help_texts_name_commands_that_exist() -> None:
    known = {" ".join(path) for path, _ in _commands() if path}
    named: set[str] = set()
    for _path, cmd in _commands():
        texts = [cmd.help or ""] + [getattr(p, "help", None) or "" for p in cmd.params]
        for text in texts:
            for words in re.findall(r"`metaskill ([a-z][a-z\- ]*)", text):
                named.add(words.strip())
    assert len(known) > 15, known
    for words in named:
        assert any(words == k or words.startswith(k + " ") for k in known), words
    assert "scenes" in named  # explore --scene points at it


def test_scenes_human_and_json() -> None:
    res = CliRunner().invoke(app, ["scenes"])
    assert res.exit_code == 0 and "rearrangement" in res.stdout and "c1" in res.stdout
    data = json.loads(CliRunner().invoke(app, ["scenes", "--json"]).stdout)
    sim = {s["name"]: s for s in data["scenes"]}["rearrangement"]
    assert sim["objects"]["cube1"] == ["item", "item-graspable", "item-loose"]
    assert "place" in sim["skills"] and sim["variants"] == ["d-cube", "d-duck"]
    one = CliRunner().invoke(app, ["scenes", "--scene", "rearrangement"])
    assert "(place ?obj - item-loose ?pos - position" in one.stdout
    bad = CliRunner().invoke(app, ["scenes", "--scene", "atlantis"])
    assert bad.exit_code == 2 and "unknown scene 'atlantis'" in bad.stderr


def test_methods_lists_the_method_table() -> None:
    from domains_store.methods import METHODS

    res = CliRunner().invoke(app, ["methods"])
    assert res.exit_code == 0, res.output
    lines = res.stdout.splitlines()
    assert [line.split()[0] for line in lines] == list(METHODS)
    for line, spec in zip(lines, METHODS.values(), strict=True):
        assert line.endswith(spec.description)


def test_bench_planner_json_runs_on_the_own_domains() -> None:
    res = CliRunner().invoke(
        app, ["bench", "planner", "--json", "--calls", "10", "--driver-calls", "1"]
    )
    assert res.exit_code == 0, res.output
    report = json.loads(res.stdout)
    assert report["calls"] == 10 and report["solved"] == 10 and report["driver_calls"] == 1
    assert "survey/instance-1" in report["workload"] and "rovers" not in report["workload"]
    assert res.stderr == ""
    res = CliRunner().invoke(app, ["bench", "planner", "--ipc-dir", "/nonexistent"])
    assert res.exit_code == 2 and "not a folder" in res.stderr


@pytest.fixture(scope="module")
def damaged_survey(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The survey domain whose `report` lost its `reported` effect, as a file."""
    truth = parse_domain((SURVEY / "domain.pddl").read_text())
    path = tmp_path_factory.mktemp("survey") / "damaged.pddl"
    path.write_text(render_domain(remove_effect(truth, "report", "reported")))
    return path


def _explore_args(damaged: Path) -> list[str]:
    return [
        "explore",
        "--world",
        "pddl",
        "--truth",
        str(SURVEY / "domain.pddl"),
        "--problem",
        str(SURVEY / "instance-1.pddl"),
        "--domain",
        str(damaged),
        "--budget",
        "30",
        "--l-max",
        "2",
    ]


def _run(args: list[str]) -> subprocess.CompletedProcess[str]:
    """The CLI in a fresh process with pipes (not a terminal)."""
    env = dict(os.environ, PYTHONPATH=str(REPO))
    return subprocess.run(
        [sys.executable, "-m", "metaskill", *args],
        capture_output=True,
        text=True,
        env=env,
        cwd=REPO,
        timeout=120,
    )


def test_explore_is_quiet_off_a_terminal_human_and_json(
    damaged_survey: Path, tmp_path: Path
) -> None:
    human = _run([*_explore_args(damaged_survey), "--plan-out", str(tmp_path / "plan.txt")])
    assert human.returncode == 0, human.stderr
    assert human.stdout.startswith("learned: case C1") and "plan:" in human.stdout
    assert "(:action report-reported-1" in human.stdout
    assert human.stderr == ""  # no progress drawn into a pipe
    assert "(report-reported-1 " in (tmp_path / "plan.txt").read_text()
    machine = _run([*_explore_args(damaged_survey), "--json"])
    assert machine.returncode == 0 and machine.stderr == ""
    data = json.loads(machine.stdout)
    assert data["status"] == "learned" and data["new_actions"] == ["report-reported-1"]


def _on_a_terminal(args: list[str]) -> tuple[int, str, bytes]:
    """Run the CLI with stderr on a pseudo-terminal: (exit code, stdout, what the terminal got)."""
    master, slave = pty.openpty()
    env = dict(os.environ, PYTHONPATH=str(REPO), TERM="xterm", COLUMNS="120")
    proc = subprocess.Popen(
        [sys.executable, "-m", "metaskill", *args],
        stdin=subprocess.DEVNULL,
        stdout=subprocess.PIPE,
        stderr=slave,
        env=env,
        cwd=REPO,
    )
    os.close(slave)
    seen = b""
    while True:
        ready, _, _ = select.select([master], [], [], 60)
        if not ready:
            break
        try:
            chunk = os.read(master, 65536)
        except OSError:  # the child closed its end
            break
        if not chunk:
            break
        seen += chunk
    os.close(master)
    out, _ = proc.communicate(timeout=60)
    return proc.returncode, out.decode(), seen


def test_explore_draws_a_progress_line_on_a_terminal_but_not_with_json(
    damaged_survey: Path,
) -> None:
    code, out, terminal = _on_a_terminal(_explore_args(damaged_survey))
    assert code == 0 and out.startswith("learned")
    assert re.search(rb"(planning|exploring|radius)", terminal), terminal
    assert b"/30 s" in terminal  # elapsed of the budget
    code, out, terminal = _on_a_terminal([*_explore_args(damaged_survey), "--json"])
    assert code == 0 and json.loads(out)["status"] == "learned"
    assert terminal.strip() == b"", terminal


def test_bench_planner_draws_progress_on_a_terminal() -> None:
    code, out, terminal = _on_a_terminal(
        ["bench", "planner", "--calls", "10", "--driver-calls", "1"]
    )
    assert code == 0 and "uncached_median_ms" in out
    assert b"calls" in terminal


def test_export_gives_files_plain_fast_downward_plans_with(tmp_path: Path) -> None:
    kb = tmp_path / "kb.json"
    goal = "(inside container1 cube1)"
    res = _run(["explore", "--scene", "pantry", "--goal", goal, "--budget", "60", "--out", str(kb)])
    assert res.returncode == 0, res.stdout + res.stderr
    learned = [w for w in res.stdout.split() if w.startswith("put-in-")]
    assert learned, res.stdout
    out = tmp_path / "pddl"
    res = _run(["export", "--kb", str(kb), "--goal", goal, "--out", str(out), "--json"])
    assert res.returncode == 0, res.stderr
    paths = json.loads(res.stdout)
    plan = _fast_downward(Path(paths["domain"]), Path(paths["problem"]), tmp_path)
    assert any(step[0].startswith("put-in-") for step in plan), plan
    # the plan is valid in the exported model and reaches the goal there
    domain = parse_domain(Path(paths["domain"]).read_text())
    problem = parse_problem(Path(paths["problem"]).read_text(), domain)
    world = SymbolicWorld(domain, problem)
    for step in plan:
        assert world.execute(step[0], step[1:]).success, step
    assert all(lit.holds_in(world.state()) for lit in problem.goal)


def _fast_downward(domain: Path, problem: Path, work: Path) -> list[tuple[str, ...]]:
    """Fast Downward's own driver (from the up-fast-downward wheel) on the files: its plan."""
    driver = fast_downward_root() / "fast-downward.py"
    proc = subprocess.run(
        [sys.executable, str(driver), "--alias", "lama-first", str(domain), str(problem)],
        capture_output=True,
        text=True,
        cwd=work,
        timeout=120,
    )
    assert proc.returncode == 0, proc.stdout[-2000:]
    lines = (work / "sas_plan").read_text().splitlines()
    return [tuple(line.strip("()").split()) for line in lines if line.startswith("(")]


def test_knowledge_options_fail_clearly(tmp_path: Path) -> None:
    both = CliRunner().invoke(
        app,
        [
            "export",
            "--kb",
            "x.json",
            "--version",
            "1",
            "--scene",
            "pantry",
            "--goal",
            "(x)",
            "--out",
            str(tmp_path),
        ],
    )
    assert both.exit_code == 2 and "not both" in both.stderr
    nostore = CliRunner().invoke(
        app,
        [
            "export",
            "--version",
            "1",
            "--data-dir",
            str(tmp_path / "none"),
            "--scene",
            "pantry",
            "--goal",
            "(holding cube1)",
            "--out",
            str(tmp_path),
        ],
        env={"DATABASE_URL": None},
    )
    assert nostore.exit_code == 2 and "no store at" in nostore.stderr
    badgoal = CliRunner().invoke(
        app, ["export", "--scene", "pantry", "--goal", "(holding ghost)", "--out", str(tmp_path)]
    )
    assert badgoal.exit_code == 2 and "unknown object 'ghost'" in badgoal.stderr


def test_an_unknown_clock_fails_before_anything_runs(tmp_path: Path) -> None:
    one = CliRunner().invoke(app, ["explore", "--scenario", "a", "--clock", "sundial"])
    assert one.exit_code == 2 and "unknown clock 'sundial'; use wall or cpu" in one.stderr
    grid = CliRunner().invoke(
        app, ["bench", "explore", "--clock", "sundial", "--out", str(tmp_path / "grid")]
    )
    assert grid.exit_code == 2 and "unknown clock" in grid.stderr
    assert not (tmp_path / "grid").exists()
    curriculum = CliRunner().invoke(app, ["bench", "lifelong", "--clock", "sundial"])
    assert curriculum.exit_code == 2 and "unknown clock" in curriculum.stderr
