"""Seeded generator of planner-suite tasks in two domains of our own, at growing sizes.

`courier`: vans drive a random road network whose road lengths are action costs (a static
function), bikes ride lanes for free, parcels ride in vehicles; a hub constant, an action
without parameters, `either` in a predicate. Each instance is written with the cost metric and
as a copy with the costs removed. `sorter`: robots on a grid push crates onto targets; the
push action has five parameters tied together by static adjacency, which is what makes
grounding expensive when parameters are bound in declaration order.

    python -m workers.bench.suite_gen OUT [--seed 0]
"""

from __future__ import annotations

import argparse
import random
import re
from pathlib import Path

COURIER = """; A courier firm (generated suite): vans drive roads whose lengths are costs,
; bikes ride lanes for free, parcels travel inside vehicles and are sealed at the hub.
(define (domain courier)
  (:requirements :strips :typing :equality :negative-preconditions :action-costs)
  (:types van bike - vehicle vehicle parcel - movable site)
  (:constants hub - site)
  (:predicates (at ?m - (either vehicle parcel) ?s - site) (in ?p - parcel ?v - vehicle)
               (road ?a ?b - site) (lane ?a ?b - site) (gate-open) (sealed ?p - parcel))
  (:functions (total-cost) - number (road-length ?a ?b - site) - number)
  (:action open-gate :parameters () :precondition (not (gate-open))
    :effect (and (gate-open) (increase (total-cost) 1)))
  (:action drive :parameters (?v - van ?from ?to - site)
    :precondition (and (at ?v ?from) (road ?from ?to) (not (= ?from ?to)))
    :effect (and (not (at ?v ?from)) (at ?v ?to) (increase (total-cost) (road-length ?from ?to))))
  (:action ride :parameters (?b - bike ?from ?to - site)
    :precondition (and (at ?b ?from) (lane ?from ?to))
    :effect (and (not (at ?b ?from)) (at ?b ?to)))
  (:action load :parameters (?p - parcel ?v - vehicle ?s - site)
    :precondition (and (at ?p ?s) (at ?v ?s) (not (sealed ?p)))
    :effect (and (not (at ?p ?s)) (in ?p ?v) (increase (total-cost) 1)))
  (:action unload :parameters (?p - parcel ?v - vehicle ?s - site)
    :precondition (and (in ?p ?v) (at ?v ?s))
    :effect (and (not (in ?p ?v)) (at ?p ?s) (increase (total-cost) 1)))
  (:action seal :parameters (?p - parcel)
    :precondition (and (at ?p hub) (gate-open))
    :effect (and (sealed ?p) (increase (total-cost) 2))))
"""

SORTER = """; Robots push crates over a grid onto targets (generated suite).
(define (domain sorter)
  (:requirements :strips :typing :negative-preconditions)
  (:types robot crate cell)
  (:predicates (robot-at ?r - robot ?c - cell) (crate-at ?k - crate ?c - cell) (free ?c - cell)
               (next ?a ?b - cell) (line ?a ?b ?c - cell) (target ?c - cell) (done ?k - crate))
  (:action walk :parameters (?r - robot ?from ?to - cell)
    :precondition (and (robot-at ?r ?from) (next ?from ?to) (free ?to))
    :effect (and (not (robot-at ?r ?from)) (robot-at ?r ?to) (free ?from) (not (free ?to))))
  (:action push :parameters (?k - crate ?beyond ?to - cell ?r - robot ?from - cell)
    :precondition (and (robot-at ?r ?from) (crate-at ?k ?to) (line ?from ?to ?beyond)
                       (free ?beyond) (not (done ?k)))
    :effect (and (not (robot-at ?r ?from)) (robot-at ?r ?to) (not (crate-at ?k ?to))
                 (crate-at ?k ?beyond) (free ?from) (not (free ?beyond))))
  (:action settle :parameters (?k - crate ?c - cell)
    :precondition (and (crate-at ?k ?c) (target ?c))
    :effect (done ?k)))
"""


def _strip_costs(text: str) -> str:
    """The same task without action costs: no cost values, no metric."""
    text = text.replace("\n  (:metric minimize (total-cost))", "")
    out = [line for line in text.splitlines() if "(= (" not in line]
    return "\n".join(out) + "\n"


def _unit_domain(text: str) -> str:
    """The domain without action costs."""
    text = re.sub(r"\s*\(increase \(total-cost\) (\([^()]*\)|\d+)\)", "", text)
    text = text.replace(" :action-costs", "")
    return "\n".join(line for line in text.splitlines() if "(:functions" not in line) + "\n"


def courier_problem(
    name: str, sites: int, vans: int, bikes: int, parcels: int, rng: random.Random
) -> str:
    names = [f"s{i}" for i in range(sites)]
    all_sites = ["hub", *names]
    edges: set[tuple[str, str]] = set()
    for i in range(1, len(all_sites)):  # a random spanning tree, then extra roads
        j = rng.randrange(i)
        edges.add((all_sites[i], all_sites[j]))
    for _ in range(sites):
        a, b = rng.sample(all_sites, 2)
        edges.add((a, b))
    init = ["(= (total-cost) 0)"]
    for a, b in sorted(edges):
        d = rng.randint(1, 9)
        init += [f"(road {a} {b})", f"(road {b} {a})"]
        init += [f"(= (road-length {a} {b}) {d})", f"(= (road-length {b} {a}) {d})"]
        if rng.random() < 0.3:
            init += [f"(lane {a} {b})", f"(lane {b} {a})"]
    vs = [f"van{i}" for i in range(vans)]
    bs = [f"bike{i}" for i in range(bikes)]
    ps = [f"parcel{i}" for i in range(parcels)]
    for v in (*vs, *bs):
        init.append(f"(at {v} {rng.choice(all_sites)})")
    goal = []
    for p in ps:
        src, dst = rng.sample(all_sites, 2)
        init.append(f"(at {p} {src})")
        goal.append("(sealed " + p + ")" if dst == "hub" else f"(at {p} {dst})")
    objects = f"{' '.join(names)} - site {' '.join(vs)} - van"
    objects += f" {' '.join(bs)} - bike" if bs else ""
    objects += f" {' '.join(ps)} - parcel"
    return (
        f"(define (problem {name})\n  (:domain courier)\n  (:objects {objects})\n"
        "  (:init\n    " + "\n    ".join(init) + ")\n"
        "  (:goal (and " + " ".join(goal) + "))\n  (:metric minimize (total-cost)))\n"
    )


def sorter_problem(name: str, side: int, robots: int, crates: int, rng: random.Random) -> str:
    cells = [(x, y) for x in range(side) for y in range(side)]

    def c(x: int, y: int) -> str:
        return f"c{x}-{y}"

    init = []
    for x, y in cells:
        for dx, dy in ((1, 0), (-1, 0), (0, 1), (0, -1)):
            if (x + dx, y + dy) in cells:
                init.append(f"(next {c(x, y)} {c(x + dx, y + dy)})")
                if (x + 2 * dx, y + 2 * dy) in cells:
                    init.append(f"(line {c(x, y)} {c(x + dx, y + dy)} {c(x + 2 * dx, y + 2 * dy)})")
    # Crates on every third cell of every third row, each with its target one cell further
    # on: solvable by one push from the free cell before it, if a robot gets there.
    spots = [(x, y) for x in range(1, side - 2, 3) for y in range(1, side - 1, 3)]
    placed = rng.sample(spots, min(crates, len(spots)))
    occupied = set()
    for i, (x, y) in enumerate(placed):
        init.append(f"(crate-at k{i} {c(x + 1, y)})")
        init.append(f"(target {c(x + 2, y)})")
        occupied.add((x + 1, y))
    starts = rng.sample([p for p in cells if p not in occupied and p[1] % 3 != 1], robots)
    for i, (x, y) in enumerate(starts):
        init.append(f"(robot-at r{i} {c(x, y)})")
        occupied.add((x, y))
    init += [f"(free {c(x, y)})" for x, y in cells if (x, y) not in occupied]
    crates = len(placed)
    objects = " ".join(c(x, y) for x, y in cells) + " - cell "
    objects += " ".join(f"r{i}" for i in range(robots)) + " - robot "
    objects += " ".join(f"k{i}" for i in range(crates)) + " - crate"
    goal = " ".join(f"(done k{i})" for i in range(crates))
    return (
        f"(define (problem {name})\n  (:domain sorter)\n  (:objects {objects})\n"
        "  (:init\n    " + "\n    ".join(init) + ")\n"
        f"  (:goal (and {goal})))\n"
    )


#: (sites, vans, bikes, parcels) and (grid side, robots, crates) per instance.
COURIER_SIZES = ((6, 1, 1, 2), (12, 2, 1, 4), (25, 3, 2, 8), (60, 4, 3, 16))
SORTER_SIZES = ((5, 1, 1), (8, 2, 2), (14, 2, 3), (22, 3, 4))


def generate(out: Path, seed: int = 0) -> list[Path]:
    """Write the suite under `out` (courier/, courier-unit/, sorter/); the paths written."""
    rng = random.Random(seed)
    written: list[Path] = []
    for folder, domain in (("courier", COURIER), ("courier-unit", None), ("sorter", SORTER)):
        (out / folder).mkdir(parents=True, exist_ok=True)
        (out / folder / "domain.pddl").write_text(domain or _unit_domain(COURIER))
    for i, size in enumerate(COURIER_SIZES, 1):
        text = courier_problem(f"courier-{i}", *size, rng)
        for folder, body in (("courier", text), ("courier-unit", _strip_costs(text))):
            path = out / folder / f"p{i:02d}.pddl"
            path.write_text(body)
            written.append(path)
    for i, (side, robots, crates) in enumerate(SORTER_SIZES, 1):
        path = out / "sorter" / f"p{i:02d}.pddl"
        path.write_text(sorter_problem(f"sorter-{i}", side, robots, crates, rng))
        written.append(path)
    return written


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("out", type=Path)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    generate(args.out, args.seed)


if __name__ == "__main__":
    main()
