"""End-to-end evaluation: spec-exact result files, verdicts that agree with the verifier."""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest

from l2f_deconflict.eval_cli import EXIT_OK, EXIT_USAGE
from l2f_deconflict.eval_cli import main as eval_main
from l2f_deconflict.evaluate import evaluate, plan_bounds
from l2f_deconflict.scenario_io import (
    RESULT_KEYS,
    ScenarioSet,
    load_results,
    load_scenarios,
    save_scenarios,
)
from l2f_deconflict.scenarios import generate
from l2f_deconflict.verify import verify_files


@pytest.fixture(scope="module")
def paper_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("eval") / "paper.npz"
    save_scenarios(path, generate("paper", 10, seed=8))
    return path


def test_cli_writes_a_spec_exact_file_that_the_verifier_confirms(paper_file, tmp_path, capsys):
    out = tmp_path / "r.npz"
    rc = eval_main(
        [
            "--scenarios",
            str(paper_file),
            "--policy",
            "greedy",
            "--rho-over-delta",
            "0.5",
            "--out",
            str(out),
            "--no-progress",
            "--summary-json",
            str(tmp_path / "s.json"),
        ]
    )
    assert rc == EXIT_OK
    raw = np.load(out, allow_pickle=False)
    assert sorted(raw.files) == sorted(RESULT_KEYS)
    shapes = {
        "p1": (10, 41, 3),
        "p2": (10, 41, 3),
        "u1": (10, 40, 3),
        "u2": (10, 40, 3),
        "separated": (10,),
        "time_s": (10,),
        "rho1": (10,),
        "rho2": (10,),
        "u_max": (),
        "v_max": (),
        "policy": (),
    }
    for key, shape in shapes.items():
        assert raw[key].shape == shape, key
    assert raw["separated"].dtype == np.bool_ and str(raw["policy"]) == "greedy"
    np.testing.assert_allclose(raw["rho1"], 0.05)  # the rho actually used is recorded
    np.testing.assert_allclose(raw["rho2"], 0.05)
    assert float(raw["u_max"]) == 5.9 and float(raw["v_max"]) == 2.0
    assert np.all(raw["time_s"] > 0.0)
    report, claimed = verify_files(paper_file, out)
    assert report.disagreements(claimed).size == 0
    summary = json.loads((tmp_path / "s.json").read_text())["runs"][0]
    assert summary["separation_rate"] == pytest.approx(float(np.mean(claimed)))
    assert summary["n_disagreements"] == 0
    printed = capsys.readouterr().out
    assert "greedy" in printed and f"{np.mean(claimed):.3f}" in printed


def test_verdicts_agree_where_greedy_fails():
    # Shared-lane overtaking: greedy fails on some (2 of these 8), so both verdicts occur.
    sset = generate("hard_inline", 8, seed=1)
    run = evaluate(sset, "greedy", rho_over_delta=0.5, progress=False)
    assert 0 < run.results.separated.sum() < 8
    assert run.disagreements.size == 0
    np.testing.assert_array_equal(run.results.separated, run.verification.separated)
    failed = np.flatnonzero(~run.results.separated)
    assert all(run.verification.verdicts[i].reasons for i in failed)


def test_plans_beyond_the_enforced_bounds_are_named_before_the_run(tmp_path, capsys):
    sset = generate("paper", 6, seed=3)
    assert plan_bounds(sset, 5.9, 2.0).n_cases == 0  # the shipped families stay inside
    fast = sset.x2.copy()
    fast[:2, :, 3:6] *= 3.0  # two cases whose UAS 2 plans 3x faster than it moves
    fast_set = replace(sset, x2=fast)
    bounds = plan_bounds(fast_set, 5.9, 2.0)
    assert bounds.n_cases == 2
    assert bounds.max_speed == pytest.approx(3.0 * np.abs(sset.x2[:2, :, 3:6]).max())
    path = tmp_path / "fast.npz"
    save_scenarios(path, fast_set)
    argv = ["--scenarios", str(path), "--policy", "greedy", "--no-progress"]
    summary = tmp_path / "s.json"
    out = tmp_path / "r.npz"
    assert eval_main([*argv, "--out", str(out), "--summary-json", str(summary)]) == 0
    err = capsys.readouterr().err
    assert "warning: the plans of 2 of 6 cases go beyond the enforced bounds" in err
    assert json.loads(summary.read_text())["meta"]["plans_beyond_bounds"] == 2
    # Separated there only where UAS 2 did not keep its plan (whose speed breaks v_max).
    res = load_results(out)
    kept = np.diff(fast[:2, :, 3:6], axis=1) / sset.dt
    for i in np.flatnonzero(res.separated[:2]):
        assert not np.allclose(res.u2[i], kept[i])
    assert eval_main([*argv, "--v-max", "6", "--out", str(tmp_path / "r6.npz")]) == 0
    assert "warning" not in capsys.readouterr().err


def test_limit_and_seed_reproduce_random_policy(paper_file):
    a = evaluate(load_scenarios(paper_file), "random", limit=4, seed=3, progress=False)
    b = evaluate(load_scenarios(paper_file), "random", limit=4, seed=3, progress=False)
    assert a.results.n_cases == 4
    np.testing.assert_array_equal(a.results.u1, b.results.u1)


def test_non_conflicting_cases_are_an_error_naming_them(tmp_path, capsys):
    sset = generate("head_on", 5, seed=1)
    x2 = sset.x2.copy()
    x2[[1, 3], :, 2] += 5.0  # 5 m higher all along: no conflict
    save_scenarios(
        tmp_path / "s.npz", ScenarioSet(sset.dt, sset.delta, sset.x1, x2, sset.rho1, sset.rho2)
    )
    rc = eval_main(
        [
            "--scenarios",
            str(tmp_path / "s.npz"),
            "--policy",
            "greedy",
            "--out",
            str(tmp_path / "r.npz"),
            "--no-progress",
        ]
    )
    assert rc == EXIT_USAGE
    err = capsys.readouterr().err
    assert "no conflict" in err and "case indices 1, 3" in err
    assert not (tmp_path / "r.npz").exists()


def test_invalid_or_unreadable_input_exits_with_a_clear_message(tmp_path, capsys):
    bad = tmp_path / "bad.npz"
    np.savez(
        bad,
        dt=np.float64(0.1),
        delta=np.float64(-1.0),
        x1=np.zeros((1, 3, 6)),
        x2=np.zeros((1, 3, 6)),
        rho1=np.zeros(1),
        rho2=np.zeros(1),
    )
    args = ["--policy", "greedy", "--out", str(tmp_path / "r.npz"), "--no-progress"]
    assert eval_main(["--scenarios", str(bad), *args]) == EXIT_USAGE
    assert "delta must be > 0, got -1.0" in capsys.readouterr().err
    assert eval_main(["--scenarios", str(tmp_path / "missing.npz"), *args]) == EXIT_USAGE
    assert "does not exist" in capsys.readouterr().err
    assert eval_main(["--scenarios", str(bad), "--policy", "nope", "--out", "x"]) == EXIT_USAGE
    assert "unknown policy 'nope'" in capsys.readouterr().err


def test_sweep_writes_table_json_and_figure_from_the_runs(paper_file, tmp_path):
    out = tmp_path / "sweep"
    rc = eval_main(
        [
            "--sweep",
            "--scenarios",
            str(paper_file),
            "--policy",
            "greedy",
            "--ratios",
            "0.5,1.15",
            "--limit",
            "5",
            "--out",
            str(out),
            "--no-progress",
        ]
    )
    assert rc == EXIT_OK
    table = json.loads((out / "table1.json").read_text())
    row = table["rows"][0]
    for ratio in ("0.5", "1.15"):
        res = load_results(out / "results" / f"greedy_rho{ratio}.npz")
        assert res.n_cases == 5
        assert row["separation_rate"][ratio] == pytest.approx(res.separation_rate)
        np.testing.assert_allclose(res.rho1, float(ratio) * 0.1)
    assert row["paper_separation_rate"]["0.5"] == 0.529  # the paper's Greedy row beside
    md = (out / "table1.md").read_text()
    assert "| greedy |" in md and "ρ/δ = 1.15" in md
    png = (out / "separation_vs_rho.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 5000


def test_cli_exits_3_when_the_project_verdict_contradicts_the_physics(paper_file, tmp_path):
    # A real greedy pipeline whose reported verdict is negated after the fact.
    from dataclasses import replace

    from l2f_deconflict.eval_cli import EXIT_DISAGREEMENT
    from l2f_deconflict.registry import make_pipeline, register_pipeline

    class Flipped:
        name = "test-flipped-verdict"

        def __init__(self, model):
            self.inner = make_pipeline("greedy", model)

        def resolve(self, case):
            r = self.inner.resolve(case)
            return replace(r, separated=not r.separated)

    register_pipeline(Flipped.name, lambda model, *, seed=None: Flipped(model), replace=True)
    out = tmp_path / "r.npz"
    rc = eval_main(
        [
            "--scenarios",
            str(paper_file),
            "--policy",
            Flipped.name,
            "--limit",
            "3",
            "--rho-over-delta",
            "1.15",
            "--out",
            str(out),
            "--no-progress",
        ]
    )
    assert rc == EXIT_DISAGREEMENT
    report, claimed = verify_files(paper_file, out)  # the file is still written
    assert report.disagreements(claimed).size == 3
