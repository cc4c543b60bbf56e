"""Benchmark report: the Markdown table and the figure in the shape of the paper's Fig. 3."""

from __future__ import annotations

import statistics
from collections.abc import Sequence
from pathlib import Path
from typing import Any

Row = dict[str, Any]


def quartiles(values: Sequence[float]) -> tuple[float, float, float]:
    """First quartile, median and third quartile of `values` (inclusive method; one value is
    all three)."""
    ordered = sorted(values)
    if len(ordered) == 1:
        return ordered[0], ordered[0], ordered[0]
    q = statistics.quantiles(ordered, n=4, method="inclusive")
    return q[0], statistics.median(ordered), q[2]


def sim_share(row: Row) -> float:
    """Simulated-physics wall share of a run: physics wall time over total wall time, where
    the run reports it; otherwise the time spent executing skills."""
    total = float(row.get("wall_s") or row.get("time_s") or 0.0)
    part = float(row.get("execution_s") or 0.0)
    return part / total if total > 0 else 0.0


def reached(row: Row) -> bool:
    """The run reached the goal in simulation (older rows: their success)."""
    return bool(row.get("reached", row["success"]))


def learned(row: Row) -> bool:
    """The run's extension was verified: the paper's success (older rows: `extended` and
    re-planned)."""
    if "learned" in row:
        return bool(row["learned"])
    return row.get("status") == "extended" and bool(row.get("solved_by_planning_after"))


def summarize(rows: Sequence[Row], methods: Sequence[str], scenarios: Sequence[str]) -> list[Row]:
    """One summary per (scenario, method): successes (learned for our methods, reached for the
    MCTS baseline, which never learns), how many reached and learned, runs, time-to-success
    quartiles, mean simulation share."""
    out: list[Row] = []
    for sc in scenarios:
        for m in methods:
            cell = [r for r in rows if r["scenario"] == sc and r["method"] == m]
            if not cell:
                continue
            times = [float(r["time_to_success_s"]) for r in cell if r["success"]]
            q = quartiles(times) if times else (float("nan"),) * 3
            out.append(
                {
                    "scenario": sc,
                    "method": m,
                    "runs": len(cell),
                    "successes": sum(1 for r in cell if r["success"]),
                    "reached": sum(1 for r in cell if reached(r)),
                    "learned": sum(1 for r in cell if learned(r)),
                    "q1": q[0],
                    "median": q[1],
                    "q3": q[2],
                    "sim_share": statistics.fmean(sim_share(r) for r in cell),
                    "planner_share": statistics.fmean(
                        float(r.get("planner_s", 0.0)) / float(r["wall_s"])
                        if r.get("wall_s")
                        else 0.0
                        for r in cell
                    ),
                    # the largest of the runs' peaks (rows from before it was measured: None)
                    "peak_rss_mib": max(
                        (float(r["peak_rss_mib"]) for r in cell if r.get("peak_rss_mib")),
                        default=None,
                    ),
                }
            )
    return out


def markdown_table(summary: Sequence[Row]) -> str:
    """The summary as a Markdown table."""
    lines = [
        "| scenario | method | successes | reached | learned | median time-to-success (s) "
        "| quartiles (s) | simulation share | planner share | peak RSS (MiB) |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for s in summary:
        if s["successes"]:
            med, quart = f"{s['median']:.2f}", f"{s['q1']:.2f} – {s['q3']:.2f}"
        else:
            med, quart = "–", "–"
        lines.append(
            f"| {s['scenario']} | {s['method']} | {s['successes']}/{s['runs']} "
            f"| {s['reached']} | {s['learned']} | {med} | {quart} "
            f"| {100 * s['sim_share']:.0f} % | {100 * s['planner_share']:.0f} % "
            f"| {_mib(s.get('peak_rss_mib'))} |"
        )
    return "\n".join(lines) + "\n"


def _mib(value: object) -> str:
    return f"{float(value):.0f}" if isinstance(value, int | float) else "–"


def ratios_vs(summary: Sequence[Row], baseline: str) -> list[Row]:
    """Per method: success rate over the baseline's, and median time-to-success over the
    baseline's, averaged over the scenarios where the baseline succeeds at all."""
    by = {(s["scenario"], s["method"]): s for s in summary}
    methods = sorted({s["method"] for s in summary} - {baseline})
    out = []
    for m in methods:
        success_gain, time_ratio = [], []
        for (sc, mm), base in by.items():
            if mm != baseline or not base["successes"] or (sc, m) not in by:
                continue
            mine = by[(sc, m)]
            rate_b = base["successes"] / base["runs"]
            rate_m = mine["successes"] / mine["runs"]
            success_gain.append(rate_m / rate_b)
            if mine["successes"]:
                time_ratio.append(mine["median"] / base["median"])
        out.append(
            {
                "method": m,
                "scenarios": len(success_gain),
                "success_ratio": statistics.fmean(success_gain) if success_gain else float("nan"),
                "time_ratio": statistics.fmean(time_ratio) if time_ratio else float("nan"),
            }
        )
    return out


def figure(
    rows: Sequence[Row],
    methods: Sequence[str],
    scenarios: Sequence[str],
    path: Path,
    budget_s: float,
) -> None:
    """Left: per scenario, time-to-success of the successful runs per method (box plots), with
    the number of runs that timed out on top. Right: mean simulation share per method."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    colors = ["#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#7f7f7f", "#8c564b"]
    fig, (ax, ax2) = plt.subplots(
        1,
        2,
        figsize=(max(8, 1.6 * len(scenarios) + 4), 4.8),
        gridspec_kw={"width_ratios": [max(3, len(scenarios)), 1.2]},
    )
    width = 0.8 / max(1, len(methods))
    for i, m in enumerate(methods):
        data, xs = [], []
        for j, sc in enumerate(scenarios):
            cell = [r for r in rows if r["scenario"] == sc and r["method"] == m]
            if not cell:
                continue
            x = j + (i - (len(methods) - 1) / 2) * width
            times = [float(r["time_to_success_s"]) for r in cell if r["success"]]
            timeouts = len(cell) - len(times)
            if times:
                data.append(times)
                xs.append(x)
            ax.text(
                x,
                1.02,
                str(timeouts),
                transform=ax.get_xaxis_transform(),
                ha="center",
                fontsize=8,
                color=colors[i % len(colors)],
            )
        if data:
            bp = ax.boxplot(
                data,
                positions=xs,
                widths=width * 0.8,
                patch_artist=True,
                manage_ticks=False,
                showfliers=True,
            )
            for patch in bp["boxes"]:
                patch.set_facecolor(colors[i % len(colors)])
        ax.plot([], [], color=colors[i % len(colors)], lw=6, label=m)
    ax.set_xticks(range(len(scenarios)), [f"({s})" for s in scenarios])
    ax.set_yscale("log")
    ax.set_ylabel("time to success (s)")
    found = [float(r["time_to_success_s"]) for r in rows if r["success"] and r["time_to_success_s"]]
    # a log axis needs a positive bottom, also when nothing succeeded
    ax.set_ylim(bottom=min(found) / 2 if found else budget_s / 1000, top=budget_s * 1.5)
    ax.set_title("timeouts per method on top", fontsize=9, pad=16)
    ax.legend(fontsize=8, ncol=len(methods), loc="lower right")
    shares = []
    for m in methods:
        cell = [r for r in rows if r["method"] == m]
        shares.append(100 * statistics.fmean(sim_share(r) for r in cell) if cell else 0.0)
    ax2.bar(
        range(len(methods)), shares, color=[colors[i % len(colors)] for i in range(len(methods))]
    )
    ax2.set_xticks(range(len(methods)), methods, rotation=45)
    ax2.set_ylabel("simulation share of total time (%)")
    ax2.set_ylim(0, 100)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
