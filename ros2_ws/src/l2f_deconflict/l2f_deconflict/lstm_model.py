"""Networks of the learned conflict resolution (CR-S) and their model file.

The paper's default (Sec. "Learning-based conflict resolution" and "Experimental setup"):
the input ``z_k = p1_k - p2_k`` (N+1 = 41 steps of 3 coordinates) feeds three stacked LSTM
layers of 128 units, then a time-distributed dense layer with a softmax over the six faces
gives one decision ``d_k`` per step (:attr:`Arch.PAPER`).

Beside it, named distinctly (:attr:`Arch.BILSTM`): the same stack made *bidirectional*.
The paper's LSTM decides ``d_k`` from ``z_0 .. z_k`` only, although the whole look-ahead
is known before any decision is made; the MILP's label at step ``k`` depends on the
future too (it holds one face over the whole conflict), so a backward pass is free
information. Nothing else changes (same input, depth, width, loss).

Input normalisation (both architectures): the network sees ``z / s`` with one scalar
``s`` [m] (:attr:`LstmConfig.input_scale`) = the root mean square of the training set's
``z`` over all samples, steps and axes, stored in the model file. One scalar for the
three axes keeps the cube's symmetry (a rotated conflict scales the same way) and, with
no offset, the sign of ``z`` (which side of the cube) is kept.

Model file (``torch.save`` of a plain dict, read with ``weights_only=True``, so loading
runs no pickled code): ``format`` = ``"l2f-crs-lstm"``, ``version``, ``config``
(:meth:`LstmConfig.to_dict`), ``state_dict`` (float32 tensors), ``meta`` (free JSON-like
dict: data, training, metrics). :func:`load_model` checks every part and raises
``ValueError`` naming the file and what is wrong.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import Enum
from pathlib import Path

import numpy as np
import torch
from torch import nn

from l2f_core.geometry import NUM_FACES

MODEL_FORMAT = "l2f-crs-lstm"
MODEL_VERSION = 1
N_INPUTS = 3
"""Input features per step: the three coordinates of ``z`` (scaled)."""


class Arch(Enum):
    """Network architecture."""

    PAPER = "paper"
    BILSTM = "bilstm"

    @classmethod
    def parse(cls, value) -> Arch:
        """An Arch from itself or its name; ValueError naming the known ones otherwise."""
        if isinstance(value, cls):
            return value
        try:
            return cls(value)
        except ValueError:
            known = [a.value for a in cls]
            raise ValueError(f"arch must be one of {known}, got {value!r}") from None


@dataclass(frozen=True)
class LstmConfig:
    """Architecture and normalisation of a CR-S network.

    Attributes
    ----------
    arch : Arch
        ``PAPER`` (unidirectional) or ``BILSTM`` (bidirectional, same depth and width).
    hidden : int
        Units per LSTM layer (and per direction) (paper: 128).
    layers : int
        Stacked LSTM layers (paper: 3).
    n_steps : int
        Horizon N; the network is trained on sequences of N+1 steps (paper: 40).
    input_scale : float
        ``s`` of the module docstring [m].
    """

    arch: Arch = Arch.PAPER
    hidden: int = 128
    layers: int = 3
    n_steps: int = 40
    input_scale: float = 1.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "arch", Arch.parse(self.arch))
        for name in ("hidden", "layers", "n_steps"):
            v = getattr(self, name)
            if isinstance(v, bool) or int(v) != v or v < 1:
                raise ValueError(f"{name} must be an int >= 1, got {v!r}")
            object.__setattr__(self, name, int(v))
        s = float(self.input_scale)
        if not np.isfinite(s) or s <= 0.0:
            raise ValueError(f"input_scale must be finite and > 0, got {self.input_scale!r}")
        object.__setattr__(self, "input_scale", s)

    @property
    def bidirectional(self) -> bool:
        """Whether the LSTM runs both ways."""
        return self.arch is Arch.BILSTM

    def to_dict(self) -> dict:
        """JSON-ready dict."""
        return {
            "arch": self.arch.value,
            "hidden": self.hidden,
            "layers": self.layers,
            "n_steps": self.n_steps,
            "input_scale": self.input_scale,
        }

    @classmethod
    def from_dict(cls, d: dict) -> LstmConfig:
        """Inverse of :meth:`to_dict` (``ValueError`` for unknown or missing keys)."""
        if not isinstance(d, dict):
            raise ValueError(f"config must be a dict, got {type(d).__name__}")
        known = {"arch", "hidden", "layers", "n_steps", "input_scale"}
        if set(d) != known:
            raise ValueError(f"config keys must be {sorted(known)}, got {sorted(d)}")
        return cls(**d)


def paper_config(input_scale: float = 1.0, n_steps: int = 40) -> LstmConfig:
    """The paper's default: 3 stacked unidirectional LSTM layers of 128."""
    return LstmConfig(Arch.PAPER, 128, 3, n_steps, input_scale)


def bilstm_config(input_scale: float = 1.0, n_steps: int = 40) -> LstmConfig:
    """The bidirectional variant: 3 stacked bidirectional LSTM layers of 128 per direction."""
    return LstmConfig(Arch.BILSTM, 128, 3, n_steps, input_scale)


class CrsNet(nn.Module):
    """Stacked LSTM + time-distributed dense layer: scaled z (B, N+1, 3) -> logits (B, N+1, 6).

    The softmax of the paper's output layer is applied by :meth:`probabilities` (and, in
    training, inside the cross-entropy loss, which takes logits for numerical stability).
    """

    def __init__(self, config: LstmConfig) -> None:
        super().__init__()
        self.config = config
        self.lstm = nn.LSTM(
            input_size=N_INPUTS,
            hidden_size=config.hidden,
            num_layers=config.layers,
            batch_first=True,
            bidirectional=config.bidirectional,
        )
        width = config.hidden * (2 if config.bidirectional else 1)
        self.head = nn.Linear(width, NUM_FACES)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """Logits (B, T, 6) for scaled inputs x (B, T, 3)."""
        h, _ = self.lstm(x)
        return self.head(h)

    def probabilities(self, x: torch.Tensor) -> torch.Tensor:
        """Softmax over the six faces (B, T, 6); each row sums to 1."""
        return torch.softmax(self.forward(x), dim=-1)

    def scale_inputs(self, z: np.ndarray | torch.Tensor) -> torch.Tensor:
        """float32 tensor ``z / s`` for z (..., 3) [m]."""
        t = torch.as_tensor(np.asarray(z, dtype=np.float32))
        return t / float(self.config.input_scale)


def input_scale_of(z: np.ndarray) -> float:
    """RMS of ``z`` (M, N+1, 3) [m] over everything: the normalisation ``s``."""
    z = np.asarray(z, dtype=float)
    if z.ndim != 3 or z.shape[-1] != 3 or z.size == 0 or not np.all(np.isfinite(z)):
        raise ValueError(f"z must be a finite non-empty (M, N+1, 3) array, got shape {z.shape}")
    s = float(np.sqrt(np.mean(z**2)))
    if s <= 0.0:
        raise ValueError("z is identically zero: no input scale")
    return s


def n_parameters(net: nn.Module) -> int:
    """Trainable parameters."""
    return int(sum(p.numel() for p in net.parameters() if p.requires_grad))


def save_model(path: str | Path, net: CrsNet, meta: dict | None = None) -> Path:
    """Write ``net`` (weights as float32) and ``meta`` to a model file; returns the path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    blob = {
        "format": MODEL_FORMAT,
        "version": MODEL_VERSION,
        "config": net.config.to_dict(),
        "state_dict": {
            k: v.detach().to("cpu", torch.float32).clone() for k, v in net.state_dict().items()
        },  # fmt: skip
        "meta": dict(meta or {}),
    }
    tmp = path.with_name(path.name + ".tmp")
    torch.save(blob, tmp)
    tmp.replace(path)
    return path


def load_model(path: str | Path) -> tuple[CrsNet, dict]:
    """Read and validate a model file; returns ``(net in eval mode, meta)``.

    Raises
    ------
    ValueError
        Naming the file and what is wrong: missing, unreadable (truncated, not a torch
        file), wrong format or version, bad config, missing / unexpected / wrong-shape /
        non-finite weights.
    """
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"model file {path} does not exist (or is not a file)")
    try:
        blob = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:  # torch raises RuntimeError, EOFError, UnpicklingError, ...
        raise ValueError(
            f"model file {path} is not a readable torch file (truncated or corrupt?): "
            f"{type(exc).__name__}: {exc}"
        ) from None
    if not isinstance(blob, dict) or blob.get("format") != MODEL_FORMAT:
        got = blob.get("format") if isinstance(blob, dict) else type(blob).__name__
        raise ValueError(f"model file {path}: format must be {MODEL_FORMAT!r}, got {got!r}")
    if blob.get("version") != MODEL_VERSION:
        raise ValueError(
            f"model file {path}: version {blob.get('version')!r} is not {MODEL_VERSION}"
        )
    try:
        config = LstmConfig.from_dict(blob.get("config"))
    except (ValueError, TypeError) as exc:
        raise ValueError(f"model file {path}: bad config: {exc}") from None
    net = CrsNet(config)
    want = net.state_dict()
    have = blob.get("state_dict")
    if not isinstance(have, dict):
        raise ValueError(f"model file {path}: state_dict missing")
    missing = sorted(set(want) - set(have))
    extra = sorted(set(have) - set(want))
    if missing or extra:
        raise ValueError(
            f"model file {path}: weights do not fit the {config.arch.value} architecture "
            f"(missing {missing}, unexpected {extra})"
        )
    for k, w in want.items():
        t = have[k]
        if not isinstance(t, torch.Tensor) or tuple(t.shape) != tuple(w.shape):
            shape = tuple(t.shape) if isinstance(t, torch.Tensor) else type(t).__name__
            raise ValueError(
                f"model file {path}: weight {k!r} has shape {shape}, the "
                f"{config.arch.value} architecture wants {tuple(w.shape)}"
            )
        if not torch.isfinite(t).all():
            raise ValueError(f"model file {path}: weight {k!r} holds non-finite values")
    net.load_state_dict(have)
    net.eval()
    meta = blob.get("meta") or {}
    return net, dict(meta)
