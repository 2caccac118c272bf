"""``./l2f results`` renders the benchmarks' JSON into docs/results.md-style tables."""

from __future__ import annotations

import json
from pathlib import Path

from l2f_tools import results_doc


def _table1(policy: str, rates: dict, mean_ms: float) -> dict:
    return {
        "policy": policy,
        "separation_rate": rates,
        "n_cases": {k: 40 for k in rates},
        "paper_separation_rate": {"0.5": 0.901},
        "time_mean_ms": mean_ms,
        "time_std_ms": 0.5,
        "time_p50_ms": 2.5,
        "time_p99_ms": 4.25,
        "paper_time_mean_ms": 9.36,
    }


def _write_fixture(bench: Path) -> None:
    bench.mkdir()
    table = {
        "benchmark": "bench_l2f_table",
        "argv": ["--families", "paper", "--count", "40"],
        "families": {
            "paper": {
                "count": 40,
                "verifier_disagreements": 0,
                "rows": [_table1("lstm", {"0.5": 0.9875, "0.95": 1.0}, 2.67)],
                "files": {},
            }
        },
    }
    (bench / "bench_l2f_table.json").write_text(json.dumps(table))
    sim = {
        "benchmark": "bench_sim",
        "results": [
            {
                "mode": "ctrl48",
                "force_model": "net_wrench",
                "n_vehicles": 32,
                "rtf_median": 29.3,
                "reference_rtf": 1.95,
                "speedup_vs_reference": 15.03,
                "tracking_error_inf_m": 0.002,
            }
        ],
    }
    (bench / "bench_sim.json").write_text(json.dumps(sim))


def test_tables_hold_the_json_values_and_missing_sections_name_their_command(tmp_path):
    bench = tmp_path / "bench"
    _write_fixture(bench)
    out = tmp_path / "docs" / "results.md"

    assert results_doc.main(["--bench-dir", str(bench), "--out", str(out)]) == 0
    text = out.read_text()

    # Table 1: the rates, the paper's figure beside, the timings and the recorded command.
    assert "| `lstm` | 0.9875 (0.901) | 1.0000 |" in text
    assert "2.67 / 0.50 (9.36)" in text
    assert "2.50 / 4.25" in text
    assert "python benchmarks/bench_l2f_table.py --families paper --count 40" in text
    # Simulator: one row with the real-time factor and the reference.
    assert "| `ctrl48` | `net_wrench` | 32 | 29.3 | 1.95 | 15.0 | 0.002 |" in text
    # A benchmark without JSON: its section says how to produce it.
    planner = text.split("## Planner", 1)[1].split("## ", 1)[0]
    assert "Not measured here" in planner
    assert "python benchmarks/bench_planner.py" in planner


def test_a_missing_bench_folder_is_refused(tmp_path, capsys):
    out = tmp_path / "r.md"
    code = results_doc.main(["--bench-dir", str(tmp_path / "none"), "--out", str(out)])
    assert code == 2
    assert "--bench-dir" in capsys.readouterr().out
    assert not out.exists()
