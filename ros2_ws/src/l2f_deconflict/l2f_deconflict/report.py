"""The paper's Table 1 (markdown + JSON) and the "separation rate vs rho/delta" figure.

Everything rendered here comes from runs of the project (:func:`l2f_deconflict.evaluate.sweep`);
the only typed-in numbers are the paper's own Table 1, :data:`PAPER_TABLE1`, printed beside
the project's for comparison and labelled as the paper's.
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from types import MappingProxyType

import numpy as np


@dataclass(frozen=True)
class PaperRow:
    """One row of the paper's Table 1 (Rodionova et al., ITSC 2020).

    Attributes
    ----------
    scheme : str
        Row label in the paper.
    rates : tuple of (float, float)
        ``(rho/delta, separation rate)`` pairs.
    time_mean_s, time_std_s : float
        Computation time of conflict resolution + CA-MPC, mean and std [s].
    """

    scheme: str
    rates: tuple[tuple[float, float], ...]
    time_mean_s: float
    time_std_s: float

    def rate(self, ratio: float) -> float | None:
        """The paper's rate at ``ratio`` (None where the paper gives none)."""
        for r, v in self.rates:
            if abs(r - ratio) < 1e-9:
                return v
        return None


PAPER_TABLE1 = MappingProxyType(
    {
        "Random": PaperRow(
            "Random", ((0.5, 0.311), (0.95, 0.609), (1.15, 0.661)), 2.02e-3, 0.17e-3
        ),
        "Greedy": PaperRow(
            "Greedy", ((0.5, 0.529), (0.95, 0.836), (1.15, 0.994)), 3.82e-3, 0.25e-3
        ),
        "L2F": PaperRow("L2F", ((0.5, 0.901), (0.95, 0.999), (1.15, 1.0)), 9.36e-3, 1.75e-3),
        "MILP": PaperRow("MILP", ((0.5, 1.0), (0.95, 1.0), (1.15, 1.0)), 68.5, 87.3),
    }
)
"""The paper's Table 1, verbatim."""

PAPER_ROW_OF = MappingProxyType(
    {
        "random": "Random",
        "greedy": "Greedy",
        "l2f": "L2F",
        "lstm": "L2F",
        "milp": "MILP",
        "milp-central": "MILP",
    }
)
"""Project pipeline name -> the paper's row it reproduces (improvements map to none)."""


def _ms(seconds: float) -> str:
    return f"{1e3 * seconds:.2f} ms" if seconds < 10.0 else f"{seconds:.1f} s"


def table1_rows(summaries: Sequence, ratios: Sequence[float], times: Mapping[str, np.ndarray]):
    """Rows of Table 1, one per policy in first-seen order.

    Parameters
    ----------
    summaries : sequence of EvalSummary
        One per (policy, ratio) run.
    ratios : sequence of float
        The table's rho/delta columns.
    times : mapping of policy to (K,) array
        Per-case wall clock pooled over the policy's runs [s] (the paper reports one
        time per scheme).

    Returns
    -------
    list of dict (JSON-ready).
    """
    rows: dict[str, dict] = {}
    for s in summaries:
        row = rows.setdefault(s.policy, {"policy": s.policy, "runs": {}})
        if s.rho_over_delta is not None:
            row["runs"][f"{s.rho_over_delta:g}"] = s
    out = []
    for policy, row in rows.items():
        t = np.asarray(times.get(policy, np.array([np.nan])), dtype=float)
        paper = PAPER_TABLE1.get(PAPER_ROW_OF.get(policy, ""), None)
        entry = {
            "policy": policy,
            "paper_row": paper.scheme if paper else None,
            "separation_rate": {},
            "verified_rate": {},
            "n_cases": {},
            "paper_separation_rate": {},
            "time_mean_ms": float(1e3 * np.mean(t)),
            "time_std_ms": float(1e3 * np.std(t)),
            "time_p50_ms": float(1e3 * np.percentile(t, 50)),
            "time_p99_ms": float(1e3 * np.percentile(t, 99)),
            "paper_time_mean_ms": 1e3 * paper.time_mean_s if paper else None,
            "paper_time_std_ms": 1e3 * paper.time_std_s if paper else None,
        }
        for ratio in ratios:
            key = f"{ratio:g}"
            s = row["runs"].get(key)
            entry["separation_rate"][key] = s.separation_rate if s else None
            entry["verified_rate"][key] = s.verified_rate if s else None
            entry["n_cases"][key] = s.n_cases if s else 0
            entry["paper_separation_rate"][key] = paper.rate(ratio) if paper else None
        out.append(entry)
    return out


def table1_markdown(rows: Sequence[Mapping], ratios: Sequence[float], meta: Mapping) -> str:
    """Table 1 in the paper's layout (rates per rho/delta, time mean/std), paper beside."""
    cols = [f"ρ/δ = {r:g}" for r in ratios]
    lines = ["# Table 1: separation rate and computation time", ""]
    for k, v in meta.items():
        lines.append(f"- {k}: {v}")
    lines += [
        "",
        "Project (this run); in parentheses the paper's value for the same scheme.",
        "",
        "| CA scheme | " + " | ".join(cols) + " | Mean | Std | p50 | p99 | cases |",
        "|---|" + "---|" * (len(cols) + 5),
    ]

    def cell(v, p):
        if v is None:
            return "n/a"
        return f"{v:.3f}" + (f" ({p:.3f})" if p is not None else "")

    for row in rows:
        rates = [
            cell(row["separation_rate"][f"{r:g}"], row["paper_separation_rate"][f"{r:g}"])
            for r in ratios
        ]
        pm, ps = row["paper_time_mean_ms"], row["paper_time_std_ms"]
        mean = _ms(row["time_mean_ms"] / 1e3) + (f" ({_ms(pm / 1e3)})" if pm else "")
        std = _ms(row["time_std_ms"] / 1e3) + (f" ({_ms(ps / 1e3)})" if ps else "")
        n = max(row["n_cases"].values()) if row["n_cases"] else 0
        lines.append(
            f"| {row['policy']} | "
            + " | ".join(rates)
            + f" | {mean} | {std} | {_ms(row['time_p50_ms'] / 1e3)} | "
            f"{_ms(row['time_p99_ms'] / 1e3)} | {n} |"
        )
    lines += [
        "",
        "Paper (Rodionova et al., ITSC 2020, Table 1), for reference:",
        "",
        "| CA scheme | " + " | ".join(cols) + " | Mean | Std |",
        "|---|" + "---|" * (len(cols) + 2),
    ]
    for p in PAPER_TABLE1.values():
        rates = [("n/a" if p.rate(r) is None else f"{p.rate(r):.3f}") for r in ratios]
        lines.append(
            f"| {p.scheme} | "
            + " | ".join(rates)
            + f" | {_ms(p.time_mean_s)} | {_ms(p.time_std_s)} |"
        )
    return "\n".join(lines) + "\n"


def plot_separation_vs_rho(
    rows: Sequence[Mapping], ratios: Sequence[float], path, title: str = ""
) -> Path:
    """PNG of separation rate vs rho/delta per policy, the paper's points hollow beside."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.0, 4.0), dpi=120)
    x = np.asarray(ratios, dtype=float)
    for i, row in enumerate(rows):
        color = f"C{i % 10}"
        y = [row["separation_rate"][f"{r:g}"] for r in ratios]
        y = np.array([np.nan if v is None else v for v in y])
        ax.plot(x, y, "o-", color=color, label=row["policy"])
        py = [row["paper_separation_rate"][f"{r:g}"] for r in ratios]
        if any(v is not None for v in py):
            py = np.array([np.nan if v is None else v for v in py])
            ax.plot(
                x,
                py,
                "o--",
                color=color,
                mfc="none",
                alpha=0.6,
                label=f"{row['paper_row']} (paper)",
            )
    ax.set_xlabel("ρ/δ")
    ax.set_ylabel("separation rate")
    ax.set_ylim(-0.02, 1.02)
    ax.grid(True, alpha=0.3)
    ax.set_title(title or "Separation rate vs ρ/δ")
    ax.legend(fontsize=7, loc="lower right")
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)
    plt.close(fig)
    return path


def write_table1(
    summaries: Sequence,
    ratios: Sequence[float],
    out_dir,
    *,
    times: Mapping[str, np.ndarray] | None = None,
    meta: Mapping | None = None,
) -> dict[str, Path]:
    """Write ``table1.md``, ``table1.json`` and ``separation_vs_rho.png`` into ``out_dir``.

    Parameters
    ----------
    summaries : sequence of EvalSummary
        One per (policy, ratio) run.
    ratios : sequence of float
        Columns.
    out_dir : str or Path
        Output folder.
    times : mapping of policy to array, optional
        Per-case times pooled per policy [s]; without it each run's mean is used.
    meta : mapping, optional
        Context (scenario file, family, seed, bounds) for the header and the JSON.

    Returns
    -------
    dict with keys ``table_md``, ``table_json``, ``figure``.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    meta = dict(meta or {})
    if times is None:
        times = {}
        for s in summaries:
            times.setdefault(s.policy, []).append(s.time_mean_s)
        times = {k: np.asarray(v) for k, v in times.items()}
    rows = table1_rows(summaries, ratios, times)
    md = out / "table1.md"
    md.write_text(table1_markdown(rows, ratios, meta))
    js = out / "table1.json"
    payload = {
        "meta": meta,
        "ratios": [float(r) for r in ratios],
        "rows": rows,
        "runs": [s.to_dict() for s in summaries],
        "paper_table1": {
            k: {
                "rates": dict((f"{r:g}", v) for r, v in p.rates),
                "time_mean_s": p.time_mean_s,
                "time_std_s": p.time_std_s,
            }
            for k, p in PAPER_TABLE1.items()
        },
    }
    js.write_text(json.dumps(payload, indent=2, default=str))
    title = f"Separation rate vs ρ/δ ({meta.get('family', 'scenarios')})"
    fig = plot_separation_vs_rho(rows, ratios, out / "separation_vs_rho.png", title=title)
    return {"table_md": md, "table_json": js, "figure": fig}
