"""Fit the work clock's remaining costs (forward kinematics, samples, skills) to CPU seconds.

Usage: python docs/bench/work/fit_costs.py docs/bench/work/calibration.jsonl

The costs of physics steps, contact queries and saved states come from a profile, the
planner's from its own CPU time (both fixed here, as in `workers.work.COSTS`); the rest, and a
constant for setting the scene up, are fitted by least squares. Prints the costs and, per cell,
the CPU seconds measured against those the counted work predicts.
"""

from __future__ import annotations

import json
import sys

import numpy as np

FIXED = {
    "physics_step": 2.8e-4,
    "contact_query": 7e-6,
    "save_state": 5e-3,
    "plan": 1.0e-3,
    "plan_operator": 1.9e-5,
    "planner_process": 1.1e-2,
    "plan_node": 1.1e-6,
}
FREE = ["fk", "sample", "skill"]


def main(path: str) -> None:
    with open(path) as f:
        rows = [json.loads(line) for line in f if line.startswith("{")]
    x = np.array([[r["counts"].get(k, 0.0) for k in FREE] + [1.0] for r in rows])
    y = np.array([r["cpu_s"] for r in rows])
    base = np.array([sum(v * r["counts"].get(k, 0.0) for k, v in FIXED.items()) for r in rows])
    w = np.linalg.lstsq(x, y - base, rcond=None)[0]
    for k, v in zip([*FREE, "scene set-up"], w, strict=True):
        sys.stdout.write(f"{k:14s} {v:.3e}\n")
    errors = []
    for r, p in zip(rows, x @ w + base, strict=True):
        e = (p - r["cpu_s"]) / r["cpu_s"] * 100
        errors.append(abs(e))
        sys.stdout.write(f"{r['cell']} measured {r['cpu_s']} s, counted {p:.2f} s ({e:+.0f} %)\n")
    sys.stdout.write(f"median |error| {np.median(errors):.1f} %, max {max(errors):.1f} %\n")


if __name__ == "__main__":
    main(sys.argv[1])
