"""Shared helpers of the CR-S tests: small networks, small labelled sets."""

from __future__ import annotations

import numpy as np
import torch

from l2f_core.model import DoubleIntegrator
from l2f_deconflict.dataset import LabelledSet
from l2f_deconflict.lstm_model import Arch, CrsNet, LstmConfig
from l2f_deconflict.milp import prune
from l2f_deconflict.policies import greedy_decisions
from l2f_deconflict.scenarios import generate

MODEL = DoubleIntegrator()


def tiny_net(arch: Arch = Arch.PAPER, hidden: int = 8, layers: int = 1, seed: int = 0) -> CrsNet:
    """A small untrained network for N = 40."""
    torch.manual_seed(seed)
    return CrsNet(LstmConfig(arch, hidden, layers, 40, 0.5)).eval()


def greedy_labelled_set(family: str, count: int, seed: int, rho: float = 0.055) -> LabelledSet:
    """Generated conflicts labelled by greedy faces (no MILP: fast, for training-loop tests)."""
    s = generate(family, count, seed)
    z = s.x1[..., 0:3] - s.x2[..., 0:3]
    labels = np.stack([greedy_decisions(zi, s.delta) for zi in z])
    binding = np.stack([~prune(s.case(i), MODEL).guaranteed for i in range(count)])
    return LabelledSet(
        x1=s.x1, x2=s.x2, labels=labels, binding=binding,
        rho1=np.full(count, rho), rho2=np.full(count, rho),
        family=np.full(count, family), status=np.full(count, "greedy"),
        delta=s.delta, dt=s.dt,
    )  # fmt: skip
