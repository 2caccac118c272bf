"""The learned conflict-resolution policy ``lstm`` (the paper's L2F): a CR-S network's faces.

:class:`LstmPolicy` reads the model file ``model_path`` (default: the shipped
:data:`SHIPPED_MODEL`). The pipelines built on it (``lstm``, ``lstm-plus``,
``lstm-plus-seq``) are made by :func:`l2f_deconflict.registry.make_pipeline`, which
passes ``model_path`` on; ``./l2f eval --model PATH`` and the nodes' ``lstm_model_path``
parameter set it.

Inference: batch 1 on the CPU inside ``torch.inference_mode()``; ``threads`` (default 1)
is passed to ``torch.set_num_threads`` when a policy is built, which is process-wide
(a 41-step batch-1 LSTM is fastest on one thread and leaves the other core to the LPs).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

from l2f_core.geometry import NUM_FACES
from l2f_core.model import DoubleIntegrator
from l2f_deconflict.case import ConflictCase
from l2f_deconflict.lstm_model import CrsNet, load_model
from l2f_deconflict.milp import prune
from l2f_deconflict.policies import greedy_decisions

SHIPPED_MODEL = Path(__file__).resolve().parent / "models" / "lstm_paper.pt"
"""The model trained in this repository (see ``models/MODEL_CARD.md``)."""

MODEL_DT_S = 0.1
"""Sampling time of the networks' training data [s]: the paper's, every shipped dataset's."""

_CACHE: dict[tuple, tuple[CrsNet, dict]] = {}


def resolve_model_path(model_path: str | Path | None = None) -> Path:
    """``model_path``, else :data:`SHIPPED_MODEL`.

    Raises
    ------
    ValueError
        When the chosen file does not exist (the message says where the path came from).
    """
    if model_path is not None:
        src, path = "model_path", Path(model_path)
    else:
        src, path = "the shipped default", SHIPPED_MODEL
    if not path.is_file():
        raise ValueError(
            f"lstm model file {path} (from {src}) does not exist; train one with "
            "'./l2f train' and pass its path as model_path"
        )
    return path


def cached_model(path: str | Path) -> tuple[CrsNet, dict]:
    """:func:`~l2f_deconflict.lstm_model.load_model`, cached by (path, size, mtime)."""
    path = Path(path).resolve()
    try:
        st = path.stat()
        key = (str(path), st.st_size, st.st_mtime_ns)
    except OSError:
        key = None
    if key is not None and key in _CACHE:
        return _CACHE[key]
    net, meta = load_model(path)
    if key is not None:
        _CACHE[key] = (net, meta)
    return net, meta


class LstmPolicy:
    """Faces from a CR-S network: ``decide(case) -> (N+1,)`` int64 Face values.

    Parameters
    ----------
    model_path : path, optional
        Model file (see :func:`resolve_model_path`); ignored when ``net`` is given.
    net : CrsNet, optional
        An in-memory network (training uses this to score the current weights).
    threads : int or None
        ``torch.set_num_threads`` value applied now (process-wide); None leaves it.
    mask_impossible : bool
        Mask faces that cannot hold for any pair of trajectories in the tubes before
        the argmax (needs ``model``); where every face is ruled out, nothing is masked.
    model : DoubleIntegrator, optional
        Dynamics for the mask.

    Attributes
    ----------
    last_probabilities : (N+1, 6) array or None
        Softmax of the latest :meth:`decide`.
    last_fell_back : bool
        Whether non-finite network outputs forced greedy faces (never seen; a guard).
    """

    name = "lstm"

    def __init__(
        self,
        model_path: str | Path | None = None,
        *,
        net: CrsNet | None = None,
        threads: int | None = 1,
        mask_impossible: bool = False,
        model: DoubleIntegrator | None = None,
    ) -> None:
        if net is None:
            self.model_path = resolve_model_path(model_path)
            net, self.meta = cached_model(self.model_path)
        else:
            if not isinstance(net, CrsNet):
                raise ValueError(f"net must be a CrsNet, got {type(net).__name__}")
            self.model_path, self.meta = None, {}
        if threads is not None:
            if isinstance(threads, bool) or int(threads) != threads or threads < 1:
                raise ValueError(f"threads must be an int >= 1 or None, got {threads!r}")
            torch.set_num_threads(int(threads))
        if mask_impossible and not isinstance(model, DoubleIntegrator):
            raise ValueError("mask_impossible needs model, a DoubleIntegrator")
        self.net = net
        self.mask_impossible = bool(mask_impossible)
        self.model = model
        self.last_probabilities: np.ndarray | None = None
        self.last_fell_back = False

    @property
    def n_steps(self) -> int:
        """Horizon N the network was trained for (it reads sequences of any length)."""
        return self.net.config.n_steps

    def check_z(self, z) -> np.ndarray:
        """``z`` as a float64 (N+1, 3) array, N >= 1 (``ValueError``: wrong shape, NaN/inf)."""
        arr = np.asarray(z, dtype=float)
        if arr.ndim != 2 or arr.shape[1] != 3 or arr.shape[0] < 2:
            raise ValueError(f"z must have shape (N+1, 3) with N >= 1, got {arr.shape}")
        if not np.all(np.isfinite(arr)):
            bad = tuple(int(i) for i in np.argwhere(~np.isfinite(arr))[0])
            raise ValueError(f"z holds a non-finite value {arr[bad]!r} at index {bad}")
        return arr

    def probabilities(self, z, dt: float = MODEL_DT_S) -> np.ndarray:
        """(N+1, 6) softmax of the network for one difference trajectory z (N+1, 3) [m].

        ``dt`` [s]: z's sampling time. The network learnt how fast z changes per step at
        :data:`MODEL_DT_S`; at another ``dt`` it reads z resampled (linearly) onto that
        time grid over the same span, and each step of z takes the probabilities of the
        grid time nearest to it (the later of two as near).
        """
        arr = self.check_z(z)
        if isinstance(dt, bool) or not np.isfinite(dt) or dt <= 0.0:
            raise ValueError(f"dt must be a finite number > 0 [s], got {dt!r}")
        times = float(dt) * np.arange(arr.shape[0])
        on_grid = abs(float(dt) - MODEL_DT_S) <= 1e-9 * MODEL_DT_S
        if on_grid:
            seq = arr
        else:
            grid = MODEL_DT_S * np.arange(int(np.floor(times[-1] / MODEL_DT_S + 1e-9)) + 1)
            if grid.size < 2:  # shorter than one model step: its two ends
                grid = np.array([0.0, times[-1]])
            seq = np.column_stack([np.interp(grid, times, arr[:, i]) for i in range(3)])
        with torch.inference_mode():
            p = self.net.probabilities(self.net.scale_inputs(seq)[None])[0]
        p = p.numpy().astype(float)
        if on_grid:
            return p
        # Nearest grid time, halves up (a step midway takes the later one's).
        nearest = np.floor(times / MODEL_DT_S + 0.5 + 1e-9).astype(int)
        nearest = np.clip(nearest, 0, p.shape[0] - 1)
        return p[nearest]

    def decide_z(
        self,
        z,
        possible: np.ndarray | None = None,
        delta: float = 0.1,
        dt: float = MODEL_DT_S,
    ) -> np.ndarray:
        """(N+1,) faces for z (N+1, 3) [m] sampled every ``dt`` [s].

        See :meth:`probabilities`; ``possible`` (N+1, 6) bool masks faces.
        """
        arr = self.check_z(z)
        p = self.probabilities(arr, dt)
        self.last_probabilities = p
        score = p.copy()
        if possible is not None:
            ok = np.asarray(possible, dtype=bool)
            rows = ok.any(axis=1)  # a step where nothing can hold keeps all faces
            score[rows] = np.where(ok[rows], score[rows], -1.0)
        d = np.argmax(score, axis=1).astype(np.int64)
        bad = ~np.all(np.isfinite(p), axis=1)
        self.last_fell_back = bool(bad.any())
        if bad.any():
            d[bad] = greedy_decisions(arr, delta)[bad]
        return np.clip(d, 0, NUM_FACES - 1)

    def decide(self, case: ConflictCase) -> np.ndarray:
        """(N+1,) int64 Face values for one conflict (the planned ``case.z``)."""
        if not isinstance(case, ConflictCase):
            raise ValueError(f"case must be a ConflictCase, got {type(case).__name__}")
        possible = prune(case, self.model).possible if self.mask_impossible else None
        return self.decide_z(case.z, possible, case.delta, case.dt)
