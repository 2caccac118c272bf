"""CR-S training: the loop learns, train() writes and selects what it says, resume works."""

import dataclasses
import importlib.util
import json
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

from l2f_deconflict.lstm_model import Arch, CrsNet, LstmConfig, load_model
from l2f_deconflict.training import (
    TrainConfig,
    _augment_batch,
    evaluate_labels,
    split_indices,
    symmetry_group,
    train,
    train_epoch,
)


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


@pytest.mark.parametrize("arch", list(Arch))
def test_a_tiny_network_memorises_a_handful_of_sequences(arch):
    # Arbitrary per-step labels of 6 random sequences: only a working loop (loss, backward,
    # optimiser step, batching) drives accuracy from chance (1/6) to ~1.
    torch.set_num_threads(1)
    torch.manual_seed(0)
    g = torch.Generator().manual_seed(0)
    x = torch.randn(6, 41, 3, generator=g)
    y = torch.randint(0, 6, (6, 41), generator=g)
    net = CrsNet(LstmConfig(arch, 32, 1, 40, 1.0))
    binding = torch.ones_like(y, dtype=torch.bool)
    _, acc0, _ = evaluate_labels(net, x, y, binding)
    opt = torch.optim.Adam(net.parameters(), lr=1e-2)
    for _ in range(100):
        loss = train_epoch(net, opt, x, y, batch_size=3, gen=g)
    _, acc, acc_b = evaluate_labels(net, x, y, binding)
    assert acc0 < 0.4
    assert acc > 0.95 and acc_b == acc and loss < 0.3


def test_split_indices():
    tr, va = split_indices(50, 0.2, 1)
    assert len(va) == 10 and len(tr) == 40 and not set(tr) & set(va)
    np.testing.assert_array_equal(split_indices(50, 0.2, 1)[1], va)
    with pytest.raises(ValueError):
        split_indices(1, 0.5, 0)
    with pytest.raises(ValueError, match="val_fraction"):
        TrainConfig(val_fraction=1.0)
    with pytest.raises(ValueError, match="arch"):
        TrainConfig(arch="cnn")


def test_train_writes_log_model_and_plot_and_resumes(tmp_path):
    data = H.greedy_labelled_set("crossing", 24, seed=5)
    cfg = TrainConfig(hidden=16, layers=1, batch_size=8, max_epochs=4, sep_cases=4,
                      sep_every=2, patience=50, threads=1, lr=3e-3, val_fraction=0.25)  # fmt: skip
    res = train(data, cfg, tmp_path, meta={"data": "greedy labels"}, progress=False)
    log = json.loads((tmp_path / "train_log.json").read_text())
    assert res.epochs_run == 4 and len(log["epochs"]) == 4 and res.stop_reason == "max_epochs"
    assert log["n_train"] + log["n_val"] == 24 and log["n_sep_cases"] == 4
    # Separation checked at epochs 2 and 4 only; greedy's reference is a rate.
    sep = [e["val_sep_rate"] for e in log["epochs"]]
    assert sep[0] is None and sep[2] is None and 0.0 <= sep[1] <= 1.0
    assert 0.0 <= log["greedy_sep_rate"] <= 1.0
    # The kept epoch is the best (separation, then validation loss) among those checked.
    checked = [e for e in log["epochs"] if e["val_sep_rate"] is not None]
    best = max(checked, key=lambda e: (e["val_sep_rate"], -e["val_loss"]))
    assert res.best_epoch == best["epoch"]
    net, meta = load_model(res.model_path)
    assert meta["epoch"] == res.best_epoch and meta["data"] == "greedy labels"
    assert meta["training"]["n_train"] == log["n_train"]
    assert (tmp_path / "learning_curves.png").read_bytes()[:4] == b"\x89PNG"
    # Resume: four more epochs continue the same log.
    cfg8 = TrainConfig(**{**cfg.to_dict(), "max_epochs": 8})
    res2 = train(data, cfg8, tmp_path, resume=True, progress=False)
    log2 = json.loads((tmp_path / "train_log.json").read_text())
    assert res2.epochs_run == 8 and [e["epoch"] for e in log2["epochs"]] == list(range(1, 9))
    assert log2["epochs"][:4] == log["epochs"]


def test_symmetry_group_maps_faces_with_their_margins_and_the_milp_optimum():
    """Every one of the 16 maps keeps each face's margin (so greedy is equivariant), and a
    mapped pair has the same MILP optimum, whose mapped decisions hold on the mapped pair's
    MILP trajectory (not always exactly its decisions: the MILP has tied optima)."""
    from l2f_core.geometry import face_margins
    from l2f_deconflict.case import ConflictCase
    from l2f_deconflict.milp import solve_milp
    from l2f_deconflict.policies import greedy_decisions
    from l2f_deconflict.scenarios import generate

    grp = symmetry_group()
    assert grp.size == 16
    assert len({(tuple(p), tuple(s)) for p, s in zip(grp.perm, grp.signs)}) == 16
    assert all(sorted(m) == list(range(6)) for m in grp.face_map)
    rng = np.random.default_rng(3)
    z = rng.normal(scale=0.2, size=(41, 3))
    faces = np.arange(6)
    for g in range(grp.size):
        zg, fg = grp.apply(g, z, faces)
        np.testing.assert_allclose(face_margins(zg, 0.1)[:, fg], face_margins(z, 0.1))
        d = greedy_decisions(z, 0.1)
        assert np.array_equal(greedy_decisions(zg, 0.1), grp.face_map[g][d])
    s = generate("hard_inline", 1, 2)
    base = ConflictCase(s.x1[0], s.x2[0], 0.055, 0.055, s.delta, s.dt)
    r0 = solve_milp(base, H.MODEL)
    for g in (5, 9, 14):  # x <-> y with flips, and pure flips

        def mapped(x, g=g):
            p, sg = grp.perm[g], grp.signs[g]
            return np.concatenate([x[:, 0:3][:, p] * sg, x[:, 3:6][:, p] * sg], axis=1)

        case = ConflictCase(mapped(base.x1), mapped(base.x2), 0.055, 0.055, s.delta, s.dt)
        r = solve_milp(case, H.MODEL)
        assert r.objective == pytest.approx(r0.objective, rel=1e-3)
        zg = r.states1[:, :3] - r.states2[:, :3]
        held = face_margins(zg, 0.1)[np.arange(41), grp.face_map[g][r0.decisions]]
        assert np.mean(held >= -1e-6) > 0.9


def test_augmented_batches_are_labelled_consistently():
    """Each augmented sequence is one group image of its source, with its labels mapped
    by the same element, and the elements vary across the batch."""
    grp = symmetry_group()
    gen = torch.Generator().manual_seed(0)
    x = torch.randn(64, 41, 3)
    y = torch.randint(6, (64, 41))
    xa, ya = _augment_batch(x, y, grp, gen)
    used = set()
    for b in range(64):
        hits = [g for g in range(grp.size)
                if np.allclose(grp.apply(g, x[b].numpy(), 0)[0], xa[b].numpy())]  # fmt: skip
        assert len(hits) == 1
        assert np.array_equal(grp.face_map[hits[0]][y[b].numpy()], ya[b].numpy())
        used.add(hits[0])
    assert len(used) > 8
    with pytest.raises(ValueError, match="augment"):
        TrainConfig(augment="yes")


def _flip_mass(net, x: torch.Tensor) -> float:
    """Mean probability per step of switching to the opposite face at the next step."""
    with torch.inference_mode():
        p = net.probabilities(x)
    opposite = [f ^ 1 for f in range(6)]
    return float((p[:, :-1, :] * p[:, 1:, opposite]).sum(-1).mean())


def test_flip_penalty_lowers_opposite_face_switches_and_binding_weight_is_used():
    # Labels that flip between opposite faces every step: plain cross-entropy learns the
    # flips; the penalty must pull the switching probability down (same seed, same data).
    torch.set_num_threads(1)
    g0 = torch.Generator().manual_seed(1)
    x = torch.randn(8, 41, 3, generator=g0)
    y = torch.tensor([[4, 5] * 20 + [4]] * 8)
    masses = {}
    for flip in (0.0, 5.0):
        torch.manual_seed(0)
        net = CrsNet(LstmConfig(Arch.PAPER, 16, 1, 40, 1.0))
        opt = torch.optim.Adam(net.parameters(), lr=1e-2)
        g = torch.Generator().manual_seed(0)
        for _ in range(60):
            train_epoch(net, opt, x, y, batch_size=4, gen=g, flip_weight=flip)
        masses[flip] = _flip_mass(net, x)
    assert masses[0.0] > 0.5 and masses[5.0] < 0.5 * masses[0.0], masses
    # Per-step weights: an all-zero weight on half the steps gives the loss of the rest.
    net = CrsNet(LstmConfig(Arch.PAPER, 8, 1, 40, 1.0))
    opt = torch.optim.SGD(net.parameters(), lr=0.0)
    w = torch.zeros(8, 41)
    w[:, :10] = 1.0
    g = torch.Generator().manual_seed(0)
    weighted = train_epoch(net, opt, x, y, batch_size=8, gen=g, weight=w)
    with torch.inference_mode():
        logits = net(x)
    first = torch.nn.functional.cross_entropy(logits[:, :10].reshape(-1, 6), y[:, :10].reshape(-1))
    assert weighted == pytest.approx(float(first), rel=1e-5)
    for bad in ({"binding_weight": 0.0}, {"flip_weight": -1.0}, {"sep_rho": float("nan")}):
        with pytest.raises(ValueError, match=next(iter(bad))):
            TrainConfig(**bad)


def test_training_can_start_from_a_model_file_and_join_datasets(tmp_path):
    from l2f_deconflict.dataset import concat_sets
    from l2f_deconflict.lstm_model import save_model

    a = H.greedy_labelled_set("crossing", 10, seed=5)
    b = H.greedy_labelled_set("head_on", 10, seed=6)
    data = concat_sets([a, b])
    assert data.n_samples == 20 and set(data.family) == {"crossing", "head_on"}
    np.testing.assert_array_equal(data.labels[10:], b.labels)
    with pytest.raises(ValueError, match="delta"):
        concat_sets([a, dataclasses.replace(a, delta=0.2)])
    init = H.tiny_net(hidden=16, seed=3)
    save_model(tmp_path / "init.pt", init, {"note": "init"})
    cfg = dict(hidden=16, layers=1, batch_size=8, max_epochs=1, sep_cases=0, threads=1,
               lr=1e-12, val_fraction=0.25, init_model=str(tmp_path / "init.pt"))  # fmt: skip
    res = train(data, TrainConfig(**cfg), tmp_path / "out", progress=False)
    net, _ = load_model(res.model_path)
    # A vanishing learning rate: the kept weights are the initial model's (and its scale).
    assert net.config.input_scale == init.config.input_scale
    for k, v in init.state_dict().items():
        torch.testing.assert_close(net.state_dict()[k], v, atol=1e-6, rtol=0)
    with pytest.raises(ValueError, match="init_model"):
        train(data, TrainConfig(**{**cfg, "hidden": 32}), tmp_path / "bad", progress=False)
