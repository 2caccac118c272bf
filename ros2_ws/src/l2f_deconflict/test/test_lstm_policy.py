"""The ``lstm`` policy and pipelines: validation, valid faces, registry, the shipped model."""

import hashlib
import importlib.util
import json
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from l2f_deconflict.case import ConflictCase
from l2f_deconflict.evaluate import evaluate
from l2f_deconflict.lstm_model import Arch, load_model, save_model
from l2f_deconflict.milp import prune
from l2f_deconflict.registry import make_pipeline, pipeline_names
from l2f_deconflict.scenarios import FAMILIES, generate


def _helpers():
    if "lstm_cases" not in sys.modules:
        spec = importlib.util.spec_from_file_location(
            "lstm_cases", Path(__file__).with_name("lstm_cases.py")
        )
        mod = importlib.util.module_from_spec(spec)
        sys.modules["lstm_cases"] = mod
        spec.loader.exec_module(mod)
    return sys.modules["lstm_cases"]


H = _helpers()
CASES = generate("paper", 3, 11)


@pytest.fixture()
def lp():
    import l2f_deconflict.lstm_policy as mod

    return mod


@pytest.fixture()
def model_file(tmp_path):
    return save_model(tmp_path / "tiny.pt", H.tiny_net(Arch.PAPER, hidden=8))


def test_decisions_are_valid_faces_and_match_the_argmax(lp):
    pol = lp.LstmPolicy(net=H.tiny_net(Arch.BILSTM), threads=1)
    for i in range(CASES.n_cases):
        d = pol.decide(CASES.case(i))
        assert d.shape == (41,) and d.dtype == np.int64
        assert d.min() >= 0 and d.max() <= 5
        np.testing.assert_array_equal(d, np.argmax(pol.last_probabilities, axis=1))
        np.testing.assert_allclose(pol.last_probabilities.sum(axis=1), 1.0, atol=1e-5)


def test_other_horizons_and_sampling_times_are_read_on_the_model_s_time_grid(lp):
    pol = lp.LstmPolicy(net=H.tiny_net(Arch.PAPER, hidden=8))

    def curve(dt, span=4.0):
        t = dt * np.arange(round(span / dt) + 1)
        return np.column_stack([0.6 * np.cos(1.3 * t) - 0.2, 0.3 * np.sin(0.7 * t), 0.05 * t])

    def line(dt):
        t = dt * np.arange(round(4.0 / dt) + 1)
        return np.column_stack([0.8 - 0.4 * t, 0.05 + 0 * t, 0.02 * t])

    coarse = pol.probabilities(curve(0.1))
    # Sampled at 0.05 s, every second step is a sample the network reads at 0.1 s; the
    # steps between take the nearest grid time's probabilities.
    fine = pol.probabilities(curve(0.05), 0.05)
    assert fine.shape == (81, 6)
    np.testing.assert_allclose(fine[::2], coarse, atol=1e-6)
    np.testing.assert_allclose(fine[1::2], coarse[1:], atol=1e-6)  # 0.05 s takes 0.1 s
    # Sampled at 0.2 s, a straight line resampled onto the 0.1-s grid is the line itself.
    np.testing.assert_allclose(
        pol.probabilities(line(0.2), 0.2), pol.probabilities(line(0.1))[::2], atol=1e-6
    )
    # A longer horizon at the model's dt: the (unidirectional) network reads it whole,
    # its first 41 steps as it reads those alone.
    long = pol.probabilities(curve(0.1, span=6.0))
    assert long.shape == (61, 6)
    np.testing.assert_allclose(long[:41], coarse, atol=1e-6)
    # decide() passes the case's dt.
    x1 = np.zeros((81, 6))
    x2 = np.zeros((81, 6))
    x2[:, 0:3] = -curve(0.05)
    case = ConflictCase(x1, x2, 0.2, 0.2, 0.1, 0.05)
    np.testing.assert_array_equal(pol.decide(case), np.argmax(fine, axis=1))


@pytest.mark.parametrize(("dt", "horizon_s"), [(0.05, 4.0), (0.2, 4.0), (0.1, 6.0)])
def test_the_shipped_lstm_evaluates_other_horizons_and_sampling_times(lp, dt, horizon_s):
    # It was trained at dt 0.1 s, N 40; scenario sets made elsewhere need not be, and it
    # evaluates them at their own N and dt.
    sset = generate(replace(FAMILIES["paper"], dt=dt, horizon_s=horizon_s), 4, seed=2)
    n1 = round(horizon_s / dt) + 1
    assert sset.x1.shape == (4, n1, 6)
    run = evaluate(sset, "lstm", rho_over_delta=1.5, progress=False)
    assert run.results.p1.shape == (4, n1, 3) and run.results.u1.shape == (4, n1 - 1, 3)
    assert run.disagreements.size == 0 and run.results.separated.sum() >= 3


def test_mask_never_picks_a_face_the_tubes_rule_out(lp):
    pol = lp.LstmPolicy(net=H.tiny_net(seed=3), mask_impossible=True, model=H.MODEL)
    for i in range(CASES.n_cases):
        case = CASES.case(i)
        possible = prune(case, H.MODEL).possible
        d = pol.decide(case)
        rows = possible.any(axis=1)
        assert np.all(possible[np.arange(41), d][rows])


def test_bad_inputs_raise_value_error(lp, model_file, tmp_path):
    pol = lp.LstmPolicy(model_file)
    with pytest.raises(ValueError, match=r"shape \(N\+1, 3\) with N >= 1, got \(40, 2\)"):
        pol.decide_z(np.zeros((40, 2)))
    with pytest.raises(ValueError, match=r"got \(1, 3\)"):
        pol.decide_z(np.zeros((1, 3)))
    for dt in (0.0, -0.1, np.nan, True):
        with pytest.raises(ValueError, match="dt must be a finite number > 0"):
            pol.decide_z(np.zeros((41, 3)), dt=dt)
    z = np.zeros((41, 3))
    z[7, 1] = np.nan
    with pytest.raises(ValueError, match=r"non-finite.*\(7, 1\)"):
        pol.decide_z(z)
    with pytest.raises(ValueError, match="ConflictCase"):
        pol.decide("case")
    with pytest.raises(ValueError, match=r"missing\.pt .*does not exist"):
        lp.LstmPolicy(tmp_path / "missing.pt")
    cut = tmp_path / "cut.pt"
    cut.write_bytes(model_file.read_bytes()[:300])
    with pytest.raises(ValueError, match=r"cut\.pt is not a readable torch file"):
        lp.LstmPolicy(cut)
    with pytest.raises(ValueError, match="threads"):
        lp.LstmPolicy(model_file, threads=0)
    with pytest.raises(ValueError, match="mask_impossible"):
        lp.LstmPolicy(model_file, mask_impossible=True)


def test_pipelines_registered_with_path_and_errors(lp, model_file, tmp_path):
    assert {"lstm", "lstm-plus", "lstm-plus-seq"} <= set(pipeline_names())
    case = CASES.case(0)
    r = make_pipeline("lstm", H.MODEL, model_path=model_file).resolve(case)
    assert r.policy == "lstm" and r.decisions.shape == (41,)
    assert lp.resolve_model_path(model_file) == model_file
    assert lp.resolve_model_path() == lp.SHIPPED_MODEL
    rp = make_pipeline("lstm-plus", H.MODEL, model_path=model_file).resolve(case)
    assert rp.policy == "lstm-plus"
    # A cascade that starts from the same decisions separates whatever Algorithm 1 does.
    assert rp.separated or not r.separated
    with pytest.raises(ValueError, match=r"pipeline 'lstm'.*none\.pt.*does not exist"):
        make_pipeline("lstm", H.MODEL, model_path=tmp_path / "none.pt")
    with pytest.raises(ValueError, match="unknown options"):
        make_pipeline("lstm", H.MODEL, model_path=model_file, colour="red")


def test_the_registry_names_the_learned_pipelines_without_importing_torch():
    code = (
        "import sys\n"
        "from l2f_deconflict.registry import POLICY_NAMES, pipeline_names\n"
        "assert 'lstm' in POLICY_NAMES and 'lstm-plus' in pipeline_names()\n"
        "assert 'torch' not in sys.modules, 'torch imported'\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True, timeout=120)


def _shipped(name: str = "lstm_paper.pt") -> Path:
    # Not via lstm_policy.SHIPPED_MODEL: the test checks that constant against this path.
    import l2f_deconflict

    return Path(l2f_deconflict.__file__).resolve().parent / "models" / name


@pytest.mark.parametrize("name", ["lstm_paper.pt", "lstm_bilstm.pt"])
def test_shipped_model_reproduces_its_recorded_numbers(lp, name):
    """Each shipped file has its recorded hash and config, and gives its recorded decisions
    (hash) and Algorithm 1 separations on the small fixed set of its record."""
    path = _shipped(name)
    if not path.is_file():
        pytest.skip(f"no shipped {name} in this checkout")
    if name == "lstm_paper.pt":
        assert lp.SHIPPED_MODEL == path
    card = json.loads(path.with_suffix(".json").read_text())
    assert hashlib.sha256(path.read_bytes()).hexdigest() == card["sha256"]
    net, meta = load_model(path)
    assert net.config.to_dict() == card["config"]
    check = card["reproduction_check"]
    s = generate(check["family"], check["count"], check["seed"])
    s = s.with_rho_over_delta(check["rho_over_delta"])
    pol = lp.LstmPolicy(path)
    d = np.stack([pol.decide(s.case(i)) for i in range(s.n_cases)]).astype(np.int64)
    assert hashlib.sha256(d.tobytes()).hexdigest() == check["decisions_sha256"]
    pipe = make_pipeline("lstm", H.MODEL, model_path=path)
    n_sep = sum(pipe.resolve(s.case(i)).separated for i in range(s.n_cases))
    assert n_sep == check["n_separated"]


def test_eval_model_flag_picks_the_network(lp, tmp_path):
    """``./l2f eval --model PATH`` runs the lstm pipeline with that file (its inputs equal
    the pipeline's built directly on that file, and differ from another network's); a
    missing file is a usage error (exit 2) naming the flag."""
    from l2f_deconflict.eval_cli import main as eval_main
    from l2f_deconflict.scenario_io import load_results, save_scenarios

    scen = save_scenarios(tmp_path / "s.npz", generate("hard_inline", 2, 3))
    nets = {
        k: save_model(tmp_path / f"{k}.pt", H.tiny_net(Arch.PAPER, hidden=8, seed=s))
        for k, s in (("a", 1), ("b", 2))
    }
    u1 = {}
    for k, path in nets.items():
        out = tmp_path / f"r_{k}.npz"
        rc = eval_main(["--scenarios", str(scen), "--policy", "lstm", "--model", str(path),
                        "--out", str(out), "--no-progress"])  # fmt: skip
        assert rc == 0
        u1[k] = load_results(out).u1
        direct = make_pipeline("lstm", H.MODEL, model_path=path).resolve(
            generate("hard_inline", 2, 3).case(0)
        )
        np.testing.assert_allclose(u1[k][0], direct.u1, atol=1e-9)
    assert not np.allclose(u1["a"], u1["b"])
    rc = eval_main(["--scenarios", str(scen), "--policy", "lstm", "--model",
                    str(tmp_path / "missing.pt"), "--out", str(tmp_path / "x.npz")])  # fmt: skip
    assert rc == 2
    rc = eval_main(["--scenarios", str(scen), "--policy", "greedy", "--model",
                    str(nets["a"]), "--out", str(tmp_path / "g.npz")])  # fmt: skip
    assert rc == 2 and not (tmp_path / "g.npz").exists()  # not silently ignored
