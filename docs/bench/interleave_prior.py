"""(b) with and without (c1)'s knowledge, seed by seed in turn, so both arms see the same load.

Usage: python docs/bench/interleave_prior.py METHODS OUT [SCENARIO PRIOR]
OUT is a `metaskill bench explore --out` folder whose priors/PRIOR.json holds the prior
(made there by a run with that prior). Prints one JSON line per run.
"""

from __future__ import annotations

import json
import sys

from workers.bench.explore import Cell, run_cell


def main(argv: list[str]) -> None:
    methods, out = argv[0].split(","), argv[1]
    scenario, prior = (argv[2], argv[3]) if len(argv) > 3 else ("b", "c1")
    keep = ("method", "seed", "learned", "time_to_success_s", "iterations", "sim_time_s")
    for method in methods:
        for seed in range(5):
            for arm, name in (("with", prior), ("without", None)):
                row = run_cell(Cell(scenario, method, seed), 120.0, out, priors={scenario: name})
                sys.stdout.write(json.dumps({"arm": arm, **{k: row.get(k) for k in keep}}) + "\n")
                sys.stdout.flush()


if __name__ == "__main__":
    main(sys.argv[1:])
