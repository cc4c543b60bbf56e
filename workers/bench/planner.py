"""Planner benchmark: a sequence-completion-like stream of small planning calls.

The workload mimics what sequence completion asks: the domain and objects stay fixed while the
initial state moves (here: a short random walk from an instance's initial state) and the
goal is small (one to three atoms that a further random walk makes true). Queries repeat now
and then, as they do in exploration, which is what the cache is for.
"""

from __future__ import annotations

import logging
import random
import statistics
import time
from collections.abc import Callable
from pathlib import Path

from domains_store.model import Atom, Domain, Literal, Problem
from domains_store.pddl_parse import parse_domain, parse_problem
from workers.planning.base import PlanningTask
from workers.planning.cache import CachingPlanner
from workers.planning.fast_downward import FastDownwardDriverPlanner, FastDownwardPlanner
from workers.planning.grounding import GroundTask, ground, split_static

log = logging.getLogger(__name__)

#: the default workload: the project's own test domains (in the repository, beside the code)
OWN_DIR = Path(__file__).resolve().parents[2] / "tests" / "pddl"
OWN_WORKLOAD = ("courier", "porter", "survey", "towers")
#: added from an IPC folder when one is given
WORKLOAD_DOMAINS = ("rovers-strips-automatic", "logistics-strips-typed")


def _walk(
    gt: GroundTask, state: frozenset[Atom], steps: int, rng: random.Random
) -> frozenset[Atom]:
    """Apply up to `steps` random applicable operators (drawn in name order, so the walk
    does not depend on the order grounding lists them in)."""
    atoms = gt.atoms
    for _ in range(steps):
        true = {gt.index[a] for a in state if a in gt.index}
        ops = sorted(
            (
                op
                for op in gt.operators
                if all(i in true for i in op.pre_pos) and not any(i in true for i in op.pre_neg)
            ),
            key=lambda op: (op.name, op.args),
        )
        if not ops:
            break
        op = rng.choice(ops)
        state = frozenset((state - {atoms[i] for i in op.delete}) | {atoms[i] for i in op.add})
    return state


def make_workload(
    instances: list[tuple[Domain, Problem]], calls: int, seed: int
) -> list[PlanningTask]:
    """`calls` tasks: a random instance, a state 0-4 random steps from its initial state, and a
    goal of 1-3 atoms made true by 1-6 further random steps."""
    rng = random.Random(seed)
    tasks: list[PlanningTask] = []
    while len(tasks) < calls:
        domain, problem = rng.choice(instances)
        objects = PlanningTask.from_problem(domain, problem).objects  # with the constants
        static, fluent = split_static(domain, problem.init)
        gt = ground(domain, objects, static, fluent)
        start = _walk(gt, problem.init, rng.randint(0, 4), rng)
        end = _walk(gt, start, rng.randint(1, 6), rng)
        new = sorted(end - start)
        if not new:
            continue
        goal = tuple(Literal(a) for a in rng.sample(new, min(len(new), rng.randint(1, 3))))
        tasks.append(PlanningTask(domain, objects, start, goal))
    return tasks


def _ms(values: list[float]) -> tuple[float, float]:
    ordered = sorted(values)
    p90 = ordered[min(len(ordered) - 1, round(0.9 * (len(ordered) - 1)))]
    return statistics.median(ordered) * 1000, p90 * 1000


def load_instances(root: Path, names: tuple[str, ...]) -> list[tuple[str, Domain, Problem]]:
    """(`name/instance-N`, domain, problem) for instances 1-4 of each domain folder in `names`;
    FileNotFoundError naming the folder if a domain is missing."""
    out = []
    for name in names:
        folder = root / name
        if not (folder / "domain.pddl").is_file():
            raise FileNotFoundError(f"no domain.pddl in {folder}")
        dom = parse_domain((folder / "domain.pddl").read_text())
        for i in (1, 2, 3, 4):
            path = folder / f"instance-{i}.pddl"
            if path.exists():
                out.append((f"{name}/{path.stem}", dom, parse_problem(path.read_text(), dom)))
    return out


def run_planner_benchmark(
    ipc_dir: Path | None = None,
    calls: int = 500,
    driver_calls: int = 60,
    seed: int = 0,
    on_call: Callable[[str], None] | None = None,
) -> dict[str, float | int | str]:
    """Run the workload three ways and return the figures (milliseconds). The workload is the
    own test domains' instances, plus rovers and logistics from `ipc_dir` when given.
    `on_call(configuration)` is called after each planner call (for a progress line)."""
    done = on_call or (lambda _name: None)
    named = load_instances(OWN_DIR, OWN_WORKLOAD)
    if ipc_dir is not None:
        named += load_instances(ipc_dir, WORKLOAD_DOMAINS)
    instances = [(dom, prob) for _, dom, prob in named]
    tasks = make_workload(instances, calls, seed)
    # Ground once per instance before timing, as a worker does once per exploration.
    for dom, prob in instances:
        ground(dom, PlanningTask.from_problem(dom, prob).objects, *split_static(dom, prob.init))

    fd = FastDownwardPlanner()
    uncached: list[float] = []
    solved = 0
    steps = 0
    for task in tasks:
        t0 = time.perf_counter()
        res = fd.solve(task, timeout_s=30)
        uncached.append(time.perf_counter() - t0)
        solved += res.solved
        steps += len(res.plan)
        done("uncached")
    cached_planner = CachingPlanner(FastDownwardPlanner())
    cached: list[float] = []
    hit_times: list[float] = []
    for task in tasks:
        before = cached_planner.hits
        t0 = time.perf_counter()
        cached_planner.solve(task, timeout_s=30)
        dt = time.perf_counter() - t0
        cached.append(dt)
        if cached_planner.hits > before:
            hit_times.append(dt)
        done("cached")
    driver = FastDownwardDriverPlanner()
    driver_times: list[float] = []
    for task in tasks[:driver_calls]:
        t0 = time.perf_counter()
        driver.solve(task, timeout_s=60)
        driver_times.append(time.perf_counter() - t0)
        done("driver")
    fd.close()
    cached_planner.close()
    driver.close()
    um, up90 = _ms(uncached)
    cm, cp90 = _ms(cached)
    dm, dp90 = _ms(driver_times)
    hm = statistics.median(hit_times) * 1000 if hit_times else float("nan")
    return {
        "workload": " ".join(name for name, _, _ in named),
        "calls": len(tasks),
        "solved": solved,
        "plan_steps": steps,
        "uncached_median_ms": round(um, 3),
        "uncached_p90_ms": round(up90, 3),
        "cached_median_ms": round(cm, 3),
        "cached_p90_ms": round(cp90, 3),
        "cache_hit_median_ms": round(hm, 4),
        "cache_hit_rate": round(cached_planner.hit_rate, 4),
        "driver_calls": len(driver_times),
        "driver_median_ms": round(dm, 3),
        "driver_p90_ms": round(dp90, 3),
        "speedup_vs_driver": round(dm / um, 2) if um else 0.0,
    }
