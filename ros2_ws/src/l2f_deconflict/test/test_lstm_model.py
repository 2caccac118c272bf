"""CR-S networks: shapes, softmax, causality of the paper's LSTM, model-file validation."""

import importlib.util
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

from l2f_deconflict.lstm_model import (
    Arch,
    CrsNet,
    LstmConfig,
    bilstm_config,
    input_scale_of,
    load_model,
    n_parameters,
    paper_config,
    save_model,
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


tiny_net = _helpers().tiny_net


@pytest.mark.parametrize("arch", list(Arch))
def test_shapes_and_softmax(arch):
    net = tiny_net(arch, hidden=8, layers=2)
    x = torch.randn(5, 41, 3, generator=torch.Generator().manual_seed(1))
    with torch.inference_mode():
        logits = net(x)
        p = net.probabilities(x)
    assert logits.shape == (5, 41, 6) and p.shape == (5, 41, 6)
    assert torch.all(p >= 0)
    torch.testing.assert_close(p.sum(-1), torch.ones(5, 41))
    torch.testing.assert_close(p, torch.softmax(logits, -1))


def test_paper_lstm_is_causal_and_the_bilstm_is_not():
    x = torch.randn(1, 41, 3, generator=torch.Generator().manual_seed(2))
    y = x.clone()
    y[0, 30:] += 1.0  # change the future only
    for arch, causal in ((Arch.PAPER, True), (Arch.BILSTM, False)):
        net = tiny_net(arch, hidden=8, layers=2)
        with torch.inference_mode():
            a, b = net(x)[0], net(y)[0]
        assert torch.allclose(a[:30], b[:30]) is causal, arch
        assert not torch.allclose(a[30:], b[30:])


def test_paper_sizes():
    # 3 x 128 LSTM on 3 inputs + dense 128 -> 6 (Keras-equivalent counts, two biases in torch)
    n = n_parameters(CrsNet(paper_config()))
    lstm = 4 * 128 * (3 + 128 + 2) + 2 * 4 * 128 * (128 + 128 + 2)
    assert n == lstm + 128 * 6 + 6
    assert n_parameters(CrsNet(bilstm_config())) > 2 * lstm


def test_input_scale():
    z = np.full((2, 41, 3), -0.3)
    assert input_scale_of(z) == pytest.approx(0.3)
    with pytest.raises(ValueError, match="z"):
        input_scale_of(np.zeros((2, 41, 3)) + np.nan)
    with pytest.raises(ValueError, match="arch"):
        LstmConfig(arch="transformer")
    with pytest.raises(ValueError, match="input_scale"):
        LstmConfig(input_scale=0.0)


def test_save_load_roundtrip_and_errors(tmp_path):
    net = tiny_net(Arch.BILSTM, hidden=8, layers=2)
    path = save_model(tmp_path / "m.pt", net, {"note": "unit test"})
    net2, meta = load_model(path)
    assert meta["note"] == "unit test" and net2.config == net.config and not net2.training
    x = torch.randn(2, 41, 3)
    with torch.inference_mode():
        torch.testing.assert_close(net(x), net2(x))

    with pytest.raises(ValueError, match=r"nope\.pt does not exist"):
        load_model(tmp_path / "nope.pt")
    cut = tmp_path / "cut.pt"
    cut.write_bytes(path.read_bytes()[:500])
    with pytest.raises(ValueError, match=r"cut\.pt is not a readable torch file"):
        load_model(cut)
    blob = torch.load(path, weights_only=True)
    blob["state_dict"]["head.weight"] = torch.zeros(6, 3)
    torch.save(blob, tmp_path / "shape.pt")
    with pytest.raises(ValueError, match=r"shape\.pt: weight 'head\.weight' has shape \(6, 3\)"):
        load_model(tmp_path / "shape.pt")
    blob = torch.load(path, weights_only=True)
    blob["state_dict"]["head.bias"][0] = float("nan")
    torch.save(blob, tmp_path / "nan.pt")
    with pytest.raises(ValueError, match="non-finite"):
        load_model(tmp_path / "nan.pt")
    blob = torch.load(path, weights_only=True)
    del blob["state_dict"]["head.bias"]
    torch.save(blob, tmp_path / "missing.pt")
    with pytest.raises(ValueError, match="missing"):
        load_model(tmp_path / "missing.pt")
    torch.save({"format": "something-else"}, tmp_path / "fmt.pt")
    with pytest.raises(ValueError, match="format"):
        load_model(tmp_path / "fmt.pt")
    blob = torch.load(path, weights_only=True)
    blob["config"]["layers"] = 0
    torch.save(blob, tmp_path / "cfg.pt")
    with pytest.raises(ValueError, match="layers"):
        load_model(tmp_path / "cfg.pt")
