"""Lifelong learning: one knowledge base carried through a curriculum of goals.

Each goal starts from its scene's initial state (in its initial-state variant) with the
knowledge learned so far. The first pass goes through the curriculum in its order; every further
pass goes through it again in a shuffled order with other seeds, where a robot that forgets
nothing solves every goal by planning alone. At the end every goal is re-checked with the final
knowledge by planning and executing it (retention).

A curriculum is the scenario table (its goals in table order) or a file with one goal per line:
a scenario id (`c1`), or goal literals followed by optional `variant=NAME` and `l_max=N`
(`# ...` comments and blank lines are skipped).
"""

from __future__ import annotations

import json
import logging
import random
import statistics
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from domains_store.defaults import DEFAULT_CLOCK, DEFAULT_L_MAX, MAX_L_MAX
from domains_store.methods import DEFAULT_METHOD
from domains_store.model import GoalRecord, KnowledgeBase, Literal
from domains_store.outcomes import JobOutcome
from domains_store.pddl_parse import parse_literals
from domains_store.validation import Invalid, parse_goal

if TYPE_CHECKING:
    from workers.explore.api import GoalOutcome
    from workers.explore.verification import Verifier, WorldPool
    from workers.planning import Planner

log = logging.getLogger(__name__)


class CurriculumError(ValueError):
    """A curriculum that cannot run; the message names the line."""


@dataclass(frozen=True)
class CurriculumGoal:
    """One goal of a curriculum."""

    label: str
    goal: tuple[Literal, ...]
    variant: str = ""
    l_max: int = DEFAULT_L_MAX

    @property
    def key(self) -> tuple[str, str]:
        return GoalRecord(self.goal, self.variant).key

    @property
    def text(self) -> str:
        return " ".join(str(g) for g in self.goal)


def table_curriculum() -> tuple[str, list[CurriculumGoal]]:
    """(scene, goals): the scenario table's goals in table order."""
    from scenarios.table import load_table

    table = load_table()
    goals = [
        CurriculumGoal(sc.id, tuple(parse_literals(sc.goal)), sc.variant or "", sc.l_max)
        for sc in table.scenarios
    ]
    return table.scene, goals


def _checked_goal(where: str, text: str, kb: KnowledgeBase | None) -> tuple[Literal, ...]:
    """The goal `text` on line `where`, checked as the API checks one (`parse_goal`: against
    `kb`, or its syntax only without); CurriculumError naming the line otherwise."""
    try:
        return parse_goal(text, kb)
    except Invalid as exc:
        raise CurriculumError(f"{where}: {str(exc).removeprefix('goal: ')}") from None


def read_curriculum(
    text: str, kb_for: Callable[[str], KnowledgeBase], variants: Sequence[str]
) -> list[CurriculumGoal]:
    """The goals of a curriculum file, each checked against the robot's initial knowledge of
    its variant (`kb_for(variant)`: as the API checks a goal) and the scene's `variants`.
    Raises CurriculumError naming the line."""
    from scenarios.table import UnknownScenario, get_scenario

    out: list[CurriculumGoal] = []
    known: dict[str, KnowledgeBase] = {}
    for n, raw in enumerate(text.splitlines(), 1):
        line = raw.split("#", 1)[0].strip()
        if not line:
            continue
        where = f"line {n}"
        if not line.startswith("("):
            try:
                sc = get_scenario(line)
            except UnknownScenario:
                raise CurriculumError(f"{where}: unknown scenario {line!r}") from None
            out.append(
                CurriculumGoal(sc.id, tuple(parse_literals(sc.goal)), sc.variant or "", sc.l_max)
            )
            continue
        depth, end = 0, -1
        for i, ch in enumerate(line):
            depth += ch == "("
            depth -= ch == ")"
            if depth == 0:
                end = i
                break
        if end < 0:
            raise CurriculumError(f"{where}: unbalanced parentheses")
        # a goal is one literal or an (and ...) of literals, then options
        goal_text, rest = line[: end + 1], line[end + 1 :].split()
        _checked_goal(where, goal_text, None)  # syntax first, then the options
        opts: dict[str, str] = {}
        for word in rest:
            if "=" not in word:
                raise CurriculumError(f"{where}: expected name=value, got {word!r}")
            k, v = word.split("=", 1)
            if k not in ("variant", "l_max"):
                raise CurriculumError(f"{where}: unknown option {k!r} (variant, l_max)")
            opts[k] = v
        variant = opts.get("variant", "")
        if variant and variant not in variants:
            names = ", ".join(variants) or "none"
            raise CurriculumError(f"{where}: unknown variant {variant!r} (known: {names})")
        if variant not in known:
            known[variant] = kb_for(variant)
        goal = _checked_goal(where, goal_text, known[variant])
        try:
            l_max = int(opts.get("l_max", DEFAULT_L_MAX))
        except ValueError:
            raise CurriculumError(f"{where}: l_max must be a number") from None
        if not 1 <= l_max <= MAX_L_MAX:
            raise CurriculumError(f"{where}: l_max must be between 1 and {MAX_L_MAX}")
        out.append(CurriculumGoal(f"g{len(out) + 1}", goal, variant, l_max))
    if not out:
        raise CurriculumError("the curriculum has no goal")
    return out


def schedule(
    goals: Sequence[CurriculumGoal], passes: int, seed: int
) -> list[tuple[int, CurriculumGoal, int]]:
    """(pass, goal, seed) for the first pass in order, then `passes` shuffled passes."""
    out = [(0, g, seed + i) for i, g in enumerate(goals)]
    for p in range(1, passes + 1):
        rng = random.Random(seed * 7919 + p)
        order = list(goals)
        rng.shuffle(order)
        out += [(p, g, seed + 1000 * p + i) for i, g in enumerate(order)]
    return out


@dataclass(frozen=True)
class BenchTools:
    """What a bench run opens and must close: the scene's worlds by variant, one planner and
    the checkers."""

    pool: WorldPool
    planner: Planner
    checkers: Sequence[Planner]

    def close(self) -> None:
        """After: the worlds, the planner and the checkers are closed."""
        self.pool.close()
        self.planner.close()
        for checker in self.checkers:
            checker.close()


@dataclass(frozen=True)
class _Bench(BenchTools):
    """What every goal of a lifelong run shares: the tools, the verifier over them, and the
    budget of a goal on `clock` (`now`)."""

    verifier: Verifier
    now: Callable[[], float]
    method: str
    budget_s: float
    clock: str


def _open_bench(
    scene: str, seed: int, method: str, budget_s: float, clock: str
) -> tuple[_Bench, KnowledgeBase]:
    """(the bench, the scene's initial knowledge): the base world opened first, then the
    checkers and a verifier of that knowledge's volatile predicates. The caller closes it."""
    from workers.explore.api import volatile_predicates
    from workers.explore.context import clock_named
    from workers.explore.verification import Verifier, WorldPool
    from workers.planning import make_checkers, make_planner
    from workers.worlds import open_scene

    def opener(variant: str) -> tuple[Any, KnowledgeBase]:
        return open_scene(scene, variant or None, seed, pictures=False)

    now = clock_named(clock)
    pool = WorldPool(opener)
    planner = make_planner()
    base = pool.get("")
    assert base is not None and base.scene_kb is not None
    kb = base.scene_kb
    checkers = make_checkers()
    verifier = Verifier(pool, planner, volatile_predicates(kb), checkers=checkers)
    bench = _Bench(
        pool=pool, planner=planner, checkers=checkers, verifier=verifier, now=now,
        method=method, budget_s=budget_s, clock=clock,
    )  # fmt: skip
    return bench, kb


def run_lifelong(
    scene: str,
    goals: Sequence[CurriculumGoal],
    *,
    passes: int = 3,
    method: str = DEFAULT_METHOD,
    budget_s: float = 300.0,
    seed: int = 0,
    separate: bool = False,
    on_row: Callable[[dict[str, Any]], None] | None = None,
    on_event: Callable[[dict[str, object]], None] | None = None,
    on_knowledge: Callable[[int, KnowledgeBase], None] | None = None,
    clock: str = DEFAULT_CLOCK,
) -> dict[str, Any]:
    """Carry one knowledge base through `goals` (then `passes` shuffled passes) and re-check
    every goal at the end; with `separate`, also explore each goal alone from the scene's
    initial knowledge for comparison; `on_knowledge(index, kb)` sees the knowledge each goal
    starts from (to replay one). Budgets and the goals' times count on `clock` (see
    `GoalRequest.clock`). Returns the report (see `metaskill bench lifelong`)."""
    bench, kb = _open_bench(scene, seed, method, budget_s, clock)
    t_all = time.perf_counter()
    separate_rows: list[dict[str, Any]] = []
    try:
        kb, rows, versions = _carry(
            bench, kb, schedule(goals, passes, seed), on_row, on_event, on_knowledge
        )
        retention = _retention(bench.verifier, kb, goals)
        if separate:
            separate_rows = _separately(bench, goals, seed)
    finally:
        bench.close()
    report = _summary(rows, retention, versions, clock, t_all, kb)
    if separate:
        _add_separate(report, separate_rows)
    report["final_kb"] = kb
    return report


def _carry(
    bench: _Bench,
    kb: KnowledgeBase,
    plan: Sequence[tuple[int, CurriculumGoal, int]],
    on_row: Callable[[dict[str, Any]], None] | None,
    on_event: Callable[[dict[str, object]], None] | None,
    on_knowledge: Callable[[int, KnowledgeBase], None] | None,
) -> tuple[KnowledgeBase, list[dict[str, Any]], int]:
    """(the knowledge after, a row per goal, the versions: 1 + the goals learned): each goal of
    `plan` (pass, goal, seed) explored in order from its variant's initial state with the
    knowledge so far, kept where the goal succeeded; `on_row` sees each row as it is made."""
    from workers.explore.api import GoalRequest, run_goal

    rows: list[dict[str, Any]] = []
    versions = 1
    for index, (p, g, run_seed) in enumerate(plan):
        entry = bench.pool.get(g.variant)
        assert entry is not None
        if on_knowledge is not None:
            on_knowledge(index, kb)
        request = GoalRequest(
            g.goal, method=bench.method, budget_s=bench.budget_s, seed=run_seed, l_max=g.l_max,
            variant=g.variant, clock=bench.clock,
        )  # fmt: skip
        t0 = bench.now()
        outcome = run_goal(
            kb,
            entry.world,
            request,
            planner=bench.planner,
            on_event=on_event,
            verifier=bench.verifier,
            initial_state=entry.initial_state,
            scene_kb=entry.scene_kb,
        )
        if outcome.success:
            kb = outcome.kb
        if outcome.status == JobOutcome.LEARNED:
            versions += 1
        row = _row(index, p, g, run_seed, outcome, round(bench.now() - t0, 3))
        rows.append(row)
        if on_row is not None:
            on_row(row)
    return kb, rows, versions


def _row(
    index: int, p: int, g: CurriculumGoal, run_seed: int, outcome: GoalOutcome, time_s: float
) -> dict[str, Any]:
    """The report's row of goal `g` explored at `index` of pass `p` with `run_seed`."""
    return {
        "index": index,
        "pass": p,
        "label": g.label,
        "goal": g.text,
        "variant": g.variant,
        "seed": run_seed,
        "status": outcome.status,
        "reached": bool(outcome.to_json()["reached"]),
        "learned": outcome.status == JobOutcome.LEARNED,
        "solved_by_planning": outcome.status == JobOutcome.SOLVED_BY_PLANNING,
        "time_s": time_s,
        "explore_s": outcome.metrics.get("explore_time_s", 0.0),
        "rechecks": len(outcome.checks),
        "phases": [
            f"{ph['phase']} {float(ph.get('time_s', 0)):.1f}s"  # type: ignore[arg-type]
            for ph in outcome.phases
        ],
        "new_actions": outcome.new_actions,
        "message": outcome.message,
    }


def _separately(bench: _Bench, goals: Sequence[CurriculumGoal], seed: int) -> list[dict[str, Any]]:
    """(label, status, time) of each goal explored alone from its variant's initial knowledge,
    with seed `seed + i` and a verifier of its own (the bench's is left as it was)."""
    from workers.explore.api import GoalRequest, run_goal
    from workers.explore.verification import Verifier

    out: list[dict[str, Any]] = []
    for i, g in enumerate(goals):
        entry = bench.pool.get(g.variant)
        assert entry is not None and entry.scene_kb is not None
        request = GoalRequest(
            g.goal, method=bench.method, budget_s=bench.budget_s, seed=seed + i, l_max=g.l_max,
            variant=g.variant, clock=bench.clock,
        )  # fmt: skip
        t0 = bench.now()
        alone = run_goal(
            entry.scene_kb,
            entry.world,
            request,
            planner=bench.planner,
            verifier=Verifier(
                bench.pool, bench.planner, bench.verifier.volatile, checkers=bench.checkers
            ),
            initial_state=entry.initial_state,
        )
        out.append({"label": g.label, "status": alone.status, "time_s": round(bench.now() - t0, 3)})
    return out


def _summary(
    rows: list[dict[str, Any]],
    retention: list[dict[str, Any]],
    versions: int,
    clock: str,
    t_all: float,
    kb: KnowledgeBase,
) -> dict[str, Any]:
    """The report's totals over the first pass and the later ones, with the rows, the
    retention checks and the size of the final knowledge `kb` (`wall_s` since `t_all`)."""
    first = [r for r in rows if r["pass"] == 0]
    later = [r for r in rows if r["pass"] > 0]
    return {
        "goals": len(first),
        "learned": sum(r["learned"] for r in first),
        "reached": sum(r["reached"] for r in first),
        "first_pass_explore_s": round(sum(r["time_s"] for r in first), 3),
        "later_passes_solved_by_planning": sum(r["solved_by_planning"] for r in later),
        "later_passes_total": len(later),
        "retention": sum(1 for r in retention if r["ok"]),
        "retention_total": len(retention),
        "versions": versions,
        "clock": clock,
        "wall_s": round(time.perf_counter() - t_all, 3),
        "rows": rows,
        "retention_checks": retention,
        "knowledge": {
            "meta_actions": len(kb.domain.meta_actions),
            "positions": len(kb.positions),
            "goals": len(kb.goals),
        },
    }


def _add_separate(report: dict[str, Any], separate_rows: list[dict[str, Any]]) -> None:
    """After: `report` has the separate rows, their total time, how many were solved and the
    first pass's time over theirs (where theirs is not zero)."""
    report["separate"] = separate_rows
    report["separate_explore_s"] = round(sum(r["time_s"] for r in separate_rows), 3)
    report["separate_solved"] = sum(r["status"] != JobOutcome.NOT_LEARNED for r in separate_rows)
    if report["separate_explore_s"]:
        report["first_pass_over_separate"] = round(
            report["first_pass_explore_s"] / report["separate_explore_s"], 3
        )


def _distinct(goals: Sequence[CurriculumGoal]) -> list[CurriculumGoal]:
    seen: set[tuple[str, str]] = set()
    out = []
    for g in goals:
        if g.key not in seen:
            seen.add(g.key)
            out.append(g)
    return out


def _retention(
    verifier: Verifier, kb: KnowledgeBase, goals: Sequence[CurriculumGoal]
) -> list[dict[str, Any]]:
    """Each distinct goal of `goals`, in order, planned and executed afresh with `kb`
    (`_fresh_check`): its label, goal, variant and the check's result."""
    retention = []
    for g in _distinct(goals):
        check = _fresh_check(verifier, kb, GoalRecord(g.goal, g.variant))
        retention.append({"label": g.label, "goal": g.text, "variant": g.variant, **check})
    return retention


def _fresh_check(verifier: Any, kb: KnowledgeBase, record: GoalRecord) -> dict[str, Any]:
    """Plan and execute `record` with `kb` (never from the verifier's cache)."""
    check = verifier.check(kb, record, fresh=True)
    return {"ok": check.ok, "message": check.message, "plan_length": check.plan_length}


def write_outputs(report: dict[str, Any], out: Path) -> None:
    """`rows.jsonl`, `report.json`, `table.md` and `figure.png` (time per goal along the
    curriculum) in `out`."""
    from domains_store.serialize import dumps

    out.mkdir(parents=True, exist_ok=True)
    rows = report["rows"]
    with (out / "rows.jsonl").open("w") as fh:
        for r in rows:
            fh.write(json.dumps(r) + "\n")
    kb = report.get("final_kb")
    if kb is not None:
        (out / "knowledge.json").write_text(dumps(kb))
    summary = {k: v for k, v in report.items() if k not in ("rows", "final_kb")}
    (out / "report.json").write_text(json.dumps(summary, indent=2))
    (out / "table.md").write_text(markdown_table(report))
    figure(rows, out / "figure.png")


def markdown_table(report: dict[str, Any]) -> str:
    lines = [
        "| # | pass | goal | variant | outcome | time (s) | re-checks |",
        "| --- | --- | --- | --- | --- | --- | --- |",
    ]
    for r in report["rows"]:
        lines.append(
            f"| {r['index']} | {r['pass']} | {r['label']} {r['goal']} | {r['variant'] or '-'} | "
            f"{r['status']} | {r['time_s']:.1f} | {r['rechecks']} |"
        )
    later = report["later_passes_total"]
    lines += [
        "",
        f"- first pass: {report['learned']} learned, {report['reached']} reached of "
        f"{report['goals']} goals in {report['first_pass_explore_s']:.1f} s",
        f"- later passes solved by planning: {report['later_passes_solved_by_planning']}/{later}",
        f"- retention: {report['retention']}/{report['retention_total']}",
        f"- versions: {report['versions']}",
    ]
    if "separate_explore_s" in report:
        lines.append(
            f"- the same goals explored separately: {report['separate_explore_s']:.1f} s "
            f"({report['separate_solved']} solved); first pass / separate = "
            f"{report.get('first_pass_over_separate', float('nan')):.2f}"
        )
    times = [r["time_s"] for r in report["rows"] if r["pass"] > 0]
    if times:
        lines.append(f"- later passes: median {statistics.median(times):.2f} s per goal")
    return "\n".join(lines) + "\n"


def figure(rows: Sequence[dict[str, Any]], path: Path) -> None:
    """Time per goal along the curriculum, coloured by outcome, passes separated."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    colours = {
        JobOutcome.LEARNED: "#2a7ab0",
        JobOutcome.SOLVED_BY_PLANNING: "#3c9d5d",
        JobOutcome.NOT_LEARNED: "#c0392b",
        JobOutcome.CANCELLED: "#999999",
    }
    fig, ax = plt.subplots(figsize=(max(6.0, 0.35 * len(rows)), 3.6))
    xs = [r["index"] for r in rows]
    ax.bar(
        xs,
        [max(r["time_s"], 0.01) for r in rows],
        color=[colours.get(r["status"], "#777777") for r in rows],
    )
    for p in sorted({r["pass"] for r in rows})[1:]:
        first = min(r["index"] for r in rows if r["pass"] == p)
        ax.axvline(first - 0.5, color="#444444", lw=0.8, ls="--")
    ax.set_yscale("log")
    ax.set_xticks(xs)
    ax.set_xticklabels([r["label"] for r in rows], rotation=90, fontsize=7)
    ax.set_ylabel("time per goal (s)")
    ax.set_title("one knowledge base through the curriculum (dashed: next pass)")
    handles = [plt.Rectangle((0, 0), 1, 1, color=c) for c in colours.values()]
    ax.legend(handles, list(colours), fontsize=7, loc="upper right")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
