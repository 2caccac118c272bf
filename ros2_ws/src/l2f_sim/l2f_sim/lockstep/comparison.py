"""Methods side by side: comparison rows from fleet.json documents, a table, a figure.

A row is one (scenario, method) cell: its fleet size, the share of runs that kept delta,
the share of UAS that kept their tube, completion over the plans' duration (mean over
runs where every UAS reached its goal), deadlocks, the smallest separation, and CPU per
UAS per cycle (median of the runs' p50, largest of their p99). The figure plots
separation kept, missions kept, completion and CPU p99 against N, one line per method.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from pathlib import Path

import numpy as np

COLUMNS = (
    ("family", "family", "{}"),
    ("uas", "N", "{}"),
    ("method", "method", "{}"),
    ("runs", "runs", "{}"),
    ("separated", "sep kept", "{:.2f}"),
    ("missions_kept", "tube kept", "{:.2f}"),
    ("all_reached", "reached", "{:.2f}"),
    ("completion_ratio", "compl/plan", "{:.2f}"),
    ("deadlocks", "deadl", "{}"),
    ("min_separation_m", "min sep m", "{:.3f}"),
    ("cpu_p50_ms", "cpu p50 ms", "{:.2f}"),
    ("cpu_p99_ms", "cpu p99 ms", "{:.2f}"),
    ("bytes_per_uas_s", "B/UAS/s", "{:.0f}"),
)
"""(row key, table heading, format) of the comparison table."""


def comparison_row(doc: dict, family: str = "") -> dict:
    """The comparison row of one method's fleet.json ``doc``."""
    runs = doc["runs"]
    s = doc["summary"]
    n = max(1, len(runs))
    ratios = [
        r["completion_s"] / r["plan_duration_s"]
        for r in runs
        if r["completion_s"] is not None and r["plan_duration_s"] > 0
    ]
    seps = [r["min_separation_m"] for r in runs if r["min_separation_m"] is not None]
    uas = sum(r["uas"] for r in runs)
    scenario = str(doc["scenario"])
    named = Path(scenario).name if scenario.endswith(".npz") else scenario.split(":")[0]
    return {
        "family": family or named,
        "scenario": doc["scenario"],
        "method": doc["method"],
        "uas": runs[0]["uas"] if runs else 0,
        "runs": s["runs"],
        "separated": s["separated"] / n,
        "missions_kept": sum(r["missions_kept"] for r in runs) / max(1, uas),
        "all_reached": s["all_reached"] / n,
        "completion_ratio": float(np.mean(ratios)) if ratios else None,
        "deadlocks": s["deadlocks"],
        "min_separation_m": min(seps) if seps else None,
        "cpu_p50_ms": float(np.median([r["cpu_ms_per_uas_cycle"]["p50"] for r in runs])),
        "cpu_p99_ms": max(r["cpu_ms_per_uas_cycle"]["p99"] for r in runs),
        "bytes_per_uas_s": float(np.mean([r["bytes_per_uas_s"] for r in runs])),
    }


def table(rows: Iterable[dict]) -> str:
    """The rows as a Markdown table."""
    head = "| " + " | ".join(h for _, h, _ in COLUMNS) + " |"
    rule = "| " + " | ".join("---" for _ in COLUMNS) + " |"
    lines = [head, rule]
    for r in rows:
        cells = ["-" if r[k] is None else fmt.format(r[k]) for k, _, fmt in COLUMNS]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def figure(rows: Sequence[dict], path: Path) -> Path:
    """Separation kept, tubes kept, completion and CPU p99 against N per method (PNG)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    panels = (
        ("separated", "runs keeping delta"),
        ("missions_kept", "UAS keeping their tube"),
        ("completion_ratio", "completion / plan duration"),
        ("cpu_p99_ms", "CPU per UAS per cycle, p99 [ms]"),
    )
    fig, axes = plt.subplots(1, 4, figsize=(17, 3.8))
    families = sorted({r["family"] for r in rows})
    methods = sorted({r["method"] for r in rows})
    colours = {m: f"C{i}" for i, m in enumerate(methods)}  # one colour per method
    markers = ["o", "s", "^", "v", "x", "d", "*", "P"]  # one marker and dash per family
    dashes = ["-", "--", ":", "-.", (0, (5, 1)), (0, (1, 3))]
    for ax, (key, label) in zip(axes, panels, strict=True):
        for m in methods:
            for f_i, fam in enumerate(families):
                cell = sorted(
                    (r for r in rows if r["method"] == m and r["family"] == fam),
                    key=lambda r: r["uas"],
                )
                xs = [r["uas"] for r in cell if r[key] is not None]
                ys = [r[key] for r in cell if r[key] is not None]
                if xs:
                    ax.plot(
                        xs, ys, color=colours[m], marker=markers[f_i % len(markers)],
                        linestyle=dashes[f_i % len(dashes)], alpha=0.8,
                        label=m if len(families) == 1 else f"{m}, {fam}",
                    )  # fmt: skip
        if key in ("separated", "missions_kept"):
            ax.set_ylim(-0.05, 1.05)
        ax.set_xlabel("UAS (N)")
        ax.set_title(label, fontsize=10)
        ax.grid(alpha=0.3)
    axes[-1].set_yscale("log")
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="center right", fontsize=7, ncol=1 + len(labels) // 16)
    fig.tight_layout(rect=(0, 0, 0.8 if len(labels) > 16 else 0.88, 1))
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp.png")
    fig.savefig(tmp, dpi=110)
    plt.close(fig)
    tmp.replace(path)
    return path
