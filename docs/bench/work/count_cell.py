"""The work counted (`workers.work.counts`) and the CPU seconds of one grid cell, as one JSON line.

Usage: python docs/bench/work/count_cell.py SCENARIO METHOD SEED BUDGET
"""

from __future__ import annotations

import json
import os
import sys
import time

from workers import work
from workers.bench.explore import Cell, run_cell


def cpu() -> float:
    t = os.times()
    return t.user + t.system + t.children_user + t.children_system


scen, method, seed, budget = sys.argv[1:5]
c0, w0, n0 = cpu(), time.perf_counter(), work.counts()
row = run_cell(Cell(scen, method, int(seed)), float(budget), "/tmp/work-calibration", clock="cpu")
c1, w1, n1 = cpu(), time.perf_counter(), work.counts()
d = {k: n1.get(k, 0) - n0.get(k, 0) for k in n1}
sys.stdout.write(
    json.dumps(
        {
            "cell": [scen, method, int(seed)],
            "cpu_s": round(c1 - c0, 3),
            "wall_s": round(w1 - w0, 3),
            "status": row["status"],
            "iterations": row["iterations"],
            "counts": d,
        }
    )
    + "\n"
)
