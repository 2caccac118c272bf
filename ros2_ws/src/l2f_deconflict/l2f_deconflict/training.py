"""Supervised training of the CR-S networks on MILP-labelled pairs (:mod:`l2f_deconflict.dataset`).

Faithful to the paper by default: categorical cross-entropy over every step of every
sequence (equal weights), Adam with learning rate 1e-3, mini-batches (the paper: batch
2 K, 2 K epochs; here batch and epochs are settings, with early stopping and a wall-clock
budget, because this machine is shared). Off by default and not in the paper (see
:class:`TrainConfig`): a heavier loss on binding steps, a penalty on opposite-face
switches between steps, symmetry augmentation, fine-tuning from a model file.

Every epoch is validated on a held-out part of the training split (never the test
split): the loss; per-step accuracy over all steps and over the *binding* steps only
(where the MILP needed a decision, see the dataset docstring; most steps of a look-ahead
are separated whatever the decision, so the all-step figure flatters); and the figure
that matters, the *separation rate* of the current network through the full
Algorithm 1 (policy -> two sequential CA-MPCs -> exact check,
:class:`~l2f_deconflict.l2f.L2fPipeline`) on the first ``sep_cases`` validation pairs at
the training radius. Greedy's rate on the same pairs is logged once as the reference.

Optional symmetry augmentation (``augment``, not in the paper): the double integrator, the
input and velocity boxes, the cube tubes and the cube of faces are all unchanged by any
sign flip of the axes and by exchanging x and y (:func:`symmetry_group`, 16 elements;
z is kept vertical because every family flies level legs). Such a map sends a pair to a
pair whose MILP optimum is the mapped optimum, so its label sequence is the mapped one
(faces permuted by ``face_map``). With ``augment`` every training sequence of every
batch is drawn through a random group element (a different one each epoch); validation
and the separation check use the data as labelled.

The kept model (``model.pt``) is the epoch of best validation separation rate, ties
broken by the lower validation loss. Training stops after ``max_epochs``, after
``max_time_s``, or when neither the validation loss nor the separation rate improved
for ``patience`` epochs. ``checkpoint.pt`` (network + optimiser + log) is written every
epoch so ``resume=True`` continues an interrupted run. ``train_log.json`` holds the
configuration and every epoch; ``learning_curves.png`` plots them (matplotlib, Agg).
"""

from __future__ import annotations

import hashlib
import json
import math
import sys
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import torch
from torch import nn

from l2f_core.geometry import NUM_FACES, opposite_face
from l2f_deconflict.dataset import LabelledSet
from l2f_deconflict.lstm_model import (
    Arch,
    CrsNet,
    LstmConfig,
    input_scale_of,
    load_model,
    n_parameters,
    save_model,
)

_OPPOSITE = [opposite_face(f) for f in range(NUM_FACES)]
"""Opposite face of each face (X_POS <-> X_NEG, ...), as an index list."""


@dataclass(frozen=True)
class TrainConfig:
    """Training settings.

    Attributes
    ----------
    arch : Arch
        Network (``paper`` or ``bilstm``).
    hidden, layers : int
        LSTM width and depth (paper: 128, 3).
    lr : float
        Adam learning rate (paper: 1e-3).
    batch_size : int
        Sequences per step.
    max_epochs : int
        Epoch limit (paper: 2000).
    max_time_s : float
        Wall-clock budget [s]; the epoch running when it expires is the last.
    patience : int
        Early stopping (module docstring).
    val_fraction : float
        Part of the training split held out for validation.
    sep_cases : int
        Validation pairs run through Algorithm 1 each epoch (0: skip).
    sep_every : int
        Run the separation check every this many epochs (and at the last).
    threads : int
        ``torch.set_num_threads`` during training. Default 1: on this shared 2-core host
        two threads made epochs 20-100x slower whenever another process held a core
        (measured: ~1.5 s vs 60-170 s per epoch of 1,440 sequences, 3 x 128).
    seed : int
        Seeds the weights, the split and the batch order.
    augment : bool
        Random symmetry augmentation of every training batch (module docstring).
    binding_weight : float
        Loss weight of the binding steps relative to the others (1: the paper's equal
        weights). The decision matters only at binding steps, and they are a minority of
        the 41, so a weight above 1 spends the network's capacity where it counts.
    sep_rho : float, optional
        Tube radius [m] of both UAS in the per-epoch separation check (default: the
        radii the data was labelled with). A radius below the training one (e.g. 0.05 m,
        rho/delta = 0.5, the hardest column of Table 1) keeps the check discriminating
        once the network separates every pair at the training radius.
    flip_weight : float
        Weight of a penalty on the probability of switching to the opposite face from one
        step to the next, ``sum_k sum_f p_k(f) p_{k+1}(opposite f)`` per step (0: the
        paper's plain cross-entropy). Such a switch asks the pair to swap sides on an axis
        within one 0.1 s step, which the CA-MPC can rarely do; a causal network that is
        unsure between two opposite faces flips its argmax between them (the failures of
        the faithful L2F at rho/delta >= 0.95). The network and its argmax decoding are
        unchanged: only what it learns is.
    init_model : str, optional
        Start from this model file's weights and input scale (same arch, width and depth)
        instead of a fresh initialisation: fine-tuning on more data.
    """

    arch: Arch = Arch.PAPER
    hidden: int = 128
    layers: int = 3
    lr: float = 1e-3
    batch_size: int = 256
    max_epochs: int = 2000
    max_time_s: float = 900.0
    patience: int = 25
    val_fraction: float = 0.1
    sep_cases: int = 200
    sep_every: int = 1
    threads: int = 1
    seed: int = 0
    augment: bool = False
    binding_weight: float = 1.0
    sep_rho: float | None = None
    flip_weight: float = 0.0
    init_model: str | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "arch", Arch.parse(self.arch))
        if not isinstance(self.augment, bool):
            raise ValueError(f"augment must be a bool, got {self.augment!r}")
        w = float(self.binding_weight)
        if not math.isfinite(w) or w <= 0.0:
            raise ValueError(f"binding_weight must be finite and > 0, got {self.binding_weight!r}")
        f = float(self.flip_weight)
        if not math.isfinite(f) or f < 0.0:
            raise ValueError(f"flip_weight must be finite and >= 0, got {self.flip_weight!r}")
        if self.sep_rho is not None:
            r = float(self.sep_rho)
            if not math.isfinite(r) or r < 0.0:
                raise ValueError(f"sep_rho must be finite and >= 0, got {self.sep_rho!r}")
        for name in ("hidden", "layers", "batch_size", "max_epochs", "patience",
                     "sep_every", "threads"):  # fmt: skip
            v = getattr(self, name)
            if isinstance(v, bool) or int(v) != v or v < 1:
                raise ValueError(f"{name} must be an int >= 1, got {v!r}")
        for name in ("sep_cases", "seed"):
            v = getattr(self, name)
            if int(v) != v or v < 0:
                raise ValueError(f"{name} must be an int >= 0, got {v!r}")
        for name in ("lr", "max_time_s"):
            v = float(getattr(self, name))
            if not math.isfinite(v) or v <= 0.0:
                raise ValueError(f"{name} must be finite and > 0, got {v!r}")
        if not 0.0 < float(self.val_fraction) < 1.0:
            raise ValueError(f"val_fraction must be in (0, 1), got {self.val_fraction!r}")

    def to_dict(self) -> dict:
        """JSON-ready dict."""
        d = asdict(self)
        d["arch"] = self.arch.value
        return d


@dataclass(frozen=True)
class EpochRecord:
    """One epoch of the log (rates in [0, 1], losses in nats per step)."""

    epoch: int
    train_loss: float
    val_loss: float
    val_acc: float
    val_acc_binding: float
    val_sep_rate: float
    wall_s: float


@dataclass(frozen=True)
class TrainResult:
    """Outcome of :func:`train`.

    Attributes
    ----------
    model_path : Path
        The kept model.
    best_epoch : int
        Its epoch.
    best : EpochRecord
        Its validation figures.
    greedy_sep_rate : float
        Greedy's separation rate on the same validation pairs (nan if not run).
    epochs_run : int
        Epochs completed.
    wall_s : float
        Training wall clock [s].
    stop_reason : str
        ``max_epochs``, ``max_time_s`` or ``patience``.
    """

    model_path: Path
    best_epoch: int
    best: EpochRecord
    greedy_sep_rate: float
    epochs_run: int
    wall_s: float
    stop_reason: str


def split_indices(n: int, val_fraction: float, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Seeded (train, validation) index split of ``n`` samples (each part non-empty)."""
    if n < 2:
        raise ValueError(f"need at least 2 samples to hold out a validation part, got {n}")
    perm = np.random.default_rng(seed).permutation(n)
    n_val = min(n - 1, max(1, int(round(val_fraction * n))))
    return np.sort(perm[n_val:]), np.sort(perm[:n_val])


def make_net(config: TrainConfig, input_scale: float, n_steps: int) -> CrsNet:
    """A freshly initialised network (weights seeded by ``config.seed``)."""
    torch.manual_seed(config.seed)
    return CrsNet(LstmConfig(config.arch, config.hidden, config.layers, n_steps, input_scale))


@dataclass(frozen=True)
class SymmetryGroup:
    """Signed axis permutations that leave the CR-S problem unchanged (module docstring).

    Element ``g`` maps ``z`` to ``z'`` with ``z'[..., a] = signs[g, a] * z[..., perm[g, a]]``
    and face ``i`` to face ``face_map[g, i]`` (``H^{face_map[g, i]} z' = H^i z`` for all z).

    Attributes
    ----------
    perm : (G, 3) int64
        Source axis of each target axis.
    signs : (G, 3) float64
        +-1 per target axis.
    face_map : (G, 6) int64
        Image of each face.
    """

    perm: np.ndarray
    signs: np.ndarray
    face_map: np.ndarray

    @property
    def size(self) -> int:
        """Number of elements G."""
        return int(self.perm.shape[0])

    def apply(self, g: int, z: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Element ``g`` applied to ``z`` (..., 3) [m] and to face indices ``faces``."""
        z = np.asarray(z, dtype=float)
        return z[..., self.perm[g]] * self.signs[g], self.face_map[g][np.asarray(faces)]


def symmetry_group() -> SymmetryGroup:
    """The 16 maps: x <-> y exchanged or not, times every sign flip of x, y, z."""
    from l2f_core.geometry import face_normals

    h = face_normals()
    perms, signs, maps = [], [], []
    for perm in ((0, 1, 2), (1, 0, 2)):
        for sx in (1.0, -1.0):
            for sy in (1.0, -1.0):
                for sz in (1.0, -1.0):
                    p, sg = np.array(perm), np.array([sx, sy, sz])
                    # H'^j z' = H^i z for every z  <=>  H'^j[a] = sg[a] H^i[p[a]].
                    hm = h[:, p] * sg
                    fm = [int(np.flatnonzero(np.all(np.isclose(h, row), axis=1))[0])
                          for row in hm]  # fmt: skip
                    perms.append(p)
                    signs.append(sg)
                    maps.append(fm)
    return SymmetryGroup(np.array(perms, dtype=np.int64), np.array(signs),
                         np.array(maps, dtype=np.int64))  # fmt: skip


def _augment_batch(xb: torch.Tensor, yb: torch.Tensor, group: SymmetryGroup, gen):
    """A random group element per sequence of (B, T, 3) inputs and (B, T) labels."""
    g = torch.randint(group.size, (xb.shape[0],), generator=gen)
    perm = torch.as_tensor(group.perm)[g]  # (B, 3)
    sign = torch.as_tensor(group.signs, dtype=xb.dtype)[g]  # (B, 3)
    fmap = torch.as_tensor(group.face_map)[g]  # (B, 6)
    xa = torch.gather(xb, 2, perm[:, None, :].expand(-1, xb.shape[1], -1)) * sign[:, None, :]
    return xa, torch.gather(fmap, 1, yb)


def train_epoch(
    net,
    opt,
    x: torch.Tensor,
    y: torch.Tensor,
    batch_size: int,
    gen,
    augment: bool = False,
    weight: torch.Tensor | None = None,
    flip_weight: float = 0.0,
) -> float:
    """One pass over (x (M, T, 3) scaled, y (M, T) int64) in shuffled batches; mean loss.

    ``augment``: each sequence through a random element of :func:`symmetry_group` (the
    binding mask is per step, so ``weight`` needs no mapping). ``weight`` (M, T): per-step
    loss weights (the loss is their weighted mean); None: equal weights. ``flip_weight``:
    see :class:`TrainConfig`.
    """
    net.train()
    perm = torch.randperm(x.shape[0], generator=gen)
    group = symmetry_group() if augment else None
    total, count = 0.0, 0
    for start in range(0, x.shape[0], batch_size):
        idx = perm[start : start + batch_size]
        xb, yb = x[idx], y[idx]
        if group is not None:
            xb, yb = _augment_batch(xb, yb, group, gen)
        logits = net(xb)
        per_step = nn.functional.cross_entropy(
            logits.reshape(-1, NUM_FACES), yb.reshape(-1), reduction="none"
        )
        if weight is None:
            loss = per_step.mean()
        else:
            wb = weight[idx].reshape(-1)
            loss = (per_step * wb).sum() / wb.sum()
        if flip_weight > 0.0:
            p = torch.softmax(logits, dim=-1)
            loss = loss + flip_weight * (p[:, :-1, :] * p[:, 1:, _OPPOSITE]).sum(-1).mean()
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()
        total += loss.item() * idx.numel()
        count += idx.numel()
    return total / max(count, 1)


def evaluate_labels(net, x: torch.Tensor, y: torch.Tensor, binding: torch.Tensor, batch=1024):
    """(loss, accuracy over all steps, accuracy over binding steps) in inference mode."""
    net.eval()
    loss_sum, correct, correct_b, n_b = 0.0, 0, 0, 0
    with torch.inference_mode():
        for s in range(0, x.shape[0], batch):
            logits = net(x[s : s + batch])
            yy, bb = y[s : s + batch], binding[s : s + batch]
            loss_sum += float(
                nn.functional.cross_entropy(
                    logits.reshape(-1, NUM_FACES), yy.reshape(-1), reduction="sum"
                )
            )
            hit = logits.argmax(-1) == yy
            correct += int(hit.sum())
            correct_b += int(hit[bb].sum())
            n_b += int(bb.sum())
    n = y.numel()
    return loss_sum / n, correct / n, (correct_b / n_b if n_b else float("nan"))


def separation_rate(policy, data: LabelledSet, model=None, rho: float | None = None) -> float:
    """Fraction of ``data``'s pairs that Algorithm 1 with ``policy`` separates exactly."""
    from l2f_core.model import DoubleIntegrator
    from l2f_deconflict.l2f import L2fPipeline

    model = model or DoubleIntegrator(dt=data.dt)
    pipe = L2fPipeline(getattr(policy, "name", "policy"), policy, model)
    ok = sum(bool(pipe.resolve(data.case(i, rho)).separated) for i in range(data.n_samples))
    return ok / data.n_samples if data.n_samples else float("nan")


def _tensors(data: LabelledSet, scale: float):
    x = torch.as_tensor((data.z / scale).astype(np.float32))
    y = torch.as_tensor(data.labels.astype(np.int64))
    b = torch.as_tensor(data.binding.astype(bool))
    return x, y, b


def json_safe(obj):
    """``obj`` with every non-finite float replaced by None (strict JSON)."""
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    if isinstance(obj, dict):
        return {k: json_safe(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [json_safe(v) for v in obj]
    return obj


def plot_curves(log: dict, path: Path) -> Path:
    """Learning curves (loss, accuracies, separation rate) to a PNG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ep = [e["epoch"] for e in log["epochs"]]
    fig, ax = plt.subplots(1, 3, figsize=(13, 3.6))
    ax[0].plot(ep, [e["train_loss"] for e in log["epochs"]], label="train")
    ax[0].plot(ep, [e["val_loss"] for e in log["epochs"]], label="validation")
    ax[0].set(xlabel="epoch", ylabel="cross-entropy per step", title="loss")
    ax[0].legend()
    ax[1].plot(ep, [e["val_acc"] for e in log["epochs"]], label="all steps")
    ax[1].plot(ep, [e["val_acc_binding"] for e in log["epochs"]], label="binding steps")
    ax[1].set(xlabel="epoch", ylabel="accuracy vs MILP label", title="validation accuracy")
    ax[1].legend()
    sep = [(e["epoch"], e["val_sep_rate"]) for e in log["epochs"] if
           math.isfinite(e["val_sep_rate"])]  # fmt: skip
    if sep:
        ax[2].plot(*zip(*sep), marker=".", label=log["config"]["arch"])
    g = log.get("greedy_sep_rate")
    if g is not None and math.isfinite(g):
        ax[2].axhline(g, color="grey", ls="--", label="greedy")
    ax[2].set(xlabel="epoch", ylabel="separation rate", title="validation, Algorithm 1")
    if ax[2].lines:  # nothing to label when the separation check was off
        ax[2].legend()
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def train(
    data: LabelledSet,
    config: TrainConfig,
    out_dir: str | Path,
    *,
    meta: dict | None = None,
    resume: bool = False,
    progress: bool = True,
) -> TrainResult:
    """Train a CR-S network on ``data`` (a training split) and write ``out_dir``.

    Parameters
    ----------
    data : LabelledSet
        Training split; ``config.val_fraction`` of it is held out for validation.
    config : TrainConfig
    out_dir : path
        Gets ``model.pt``, ``checkpoint.pt``, ``train_log.json``, ``learning_curves.png``.
    meta : dict, optional
        Extra JSON-like facts stored in the model file (e.g. the dataset folder).
    resume : bool
        Continue from ``out_dir/checkpoint.pt`` if present.
    progress : bool
        One line per epoch on stderr.
    """
    from l2f_deconflict.lstm_policy import LstmPolicy
    from l2f_deconflict.policies import GreedyPolicy

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    torch.set_num_threads(config.threads)
    tr_idx, va_idx = split_indices(data.n_samples, config.val_fraction, config.seed)
    tr, va = data.subset(tr_idx), data.subset(va_idx)
    if config.init_model is not None:
        net, _ = load_model(config.init_model)
        want = (config.arch, config.hidden, config.layers, data.labels.shape[1] - 1)
        have = (net.config.arch, net.config.hidden, net.config.layers, net.config.n_steps)
        if have != want:
            raise ValueError(
                f"init_model {config.init_model}: (arch, hidden, layers, n_steps) = {have}, "
                f"the training asks for {want}"
            )
        scale = float(net.config.input_scale)
    else:
        scale = input_scale_of(tr.z)
        net = make_net(config, scale, data.labels.shape[1] - 1)
    opt = torch.optim.Adam(net.parameters(), lr=config.lr)
    gen = torch.Generator().manual_seed(config.seed)
    xt, yt, bt = _tensors(tr, scale)
    wt = None
    if config.binding_weight != 1.0:
        wt = 1.0 + (float(config.binding_weight) - 1.0) * bt.to(torch.float32)
    xv, yv, bv = _tensors(va, scale)
    sep_set = va.subset(slice(0, min(config.sep_cases, va.n_samples)))
    log = {
        "config": config.to_dict(),
        "n_train": tr.n_samples,
        "n_val": va.n_samples,
        "n_sep_cases": sep_set.n_samples if config.sep_cases else 0,
        "input_scale_m": scale,
        "n_parameters": n_parameters(net),
        "torch_threads": torch.get_num_threads(),
        "epochs": [],
        "greedy_sep_rate": float("nan"),
    }
    best_key, best_ep, best_rec = None, 0, None
    start_epoch, wall0 = 1, 0.0
    ckpt = out / "checkpoint.pt"
    if resume and ckpt.exists():
        # Our own checkpoint (optimiser state holds plain Python objects).
        c = torch.load(ckpt, map_location="cpu", weights_only=False)
        net.load_state_dict(c["net"])
        opt.load_state_dict(c["opt"])
        gen.set_state(c["gen"])
        log = {**c["log"], "config": config.to_dict(), "resumed_at_epoch": c["epoch"]}
        start_epoch, wall0 = c["epoch"] + 1, c["wall_s"]
        best_ep = c["best_epoch"]
        best_rec = EpochRecord(**log["epochs"][best_ep - 1]) if best_ep else None
        best_key = c["best_key"]
    elif config.sep_cases:
        log["greedy_sep_rate"] = separation_rate(GreedyPolicy(), sep_set, rho=config.sep_rho)
    t0 = time.perf_counter() - wall0
    since_loss = since_sep = 0
    best_loss = min((e["val_loss"] for e in log["epochs"]), default=math.inf)
    best_sep = max((e["val_sep_rate"] for e in log["epochs"]
                    if math.isfinite(e["val_sep_rate"])), default=-math.inf)  # fmt: skip
    stop = "max_epochs"
    epoch = start_epoch - 1
    for epoch in range(start_epoch, config.max_epochs + 1):
        tl = train_epoch(
            net, opt, xt, yt, config.batch_size, gen, config.augment, wt, config.flip_weight
        )
        vl, acc, acc_b = evaluate_labels(net, xv, yv, bv)
        elapsed = time.perf_counter() - t0
        last = epoch == config.max_epochs or elapsed >= config.max_time_s
        sep = float("nan")
        if config.sep_cases and (epoch % config.sep_every == 0 or last):
            sep = separation_rate(LstmPolicy(net=net, threads=None), sep_set, rho=config.sep_rho)
        rec = EpochRecord(epoch, tl, vl, acc, acc_b, sep, time.perf_counter() - t0)
        log["epochs"].append(asdict(rec))
        since_loss = 0 if vl < best_loss - 1e-6 else since_loss + 1
        best_loss = min(best_loss, vl)
        if math.isfinite(sep):
            since_sep = 0 if sep > best_sep + 1e-12 else since_sep + 1
            best_sep = max(best_sep, sep)
        key = (sep if math.isfinite(sep) else -1.0, -vl)
        if not config.sep_cases:
            key = (0.0, -vl)
        if best_key is None or key > tuple(best_key):
            best_key, best_ep, best_rec = key, epoch, rec
            save_model(out / "model.pt", net, {**(meta or {}), "epoch": epoch,
                                               "validation": asdict(rec)})  # fmt: skip
        torch.save(
            {"net": net.state_dict(), "opt": opt.state_dict(), "gen": gen.get_state(),
             "log": log, "epoch": epoch, "wall_s": time.perf_counter() - t0,
             "best_epoch": best_ep, "best_key": list(best_key)},
            ckpt,
        )  # fmt: skip
        if progress:
            print(
                f"epoch {epoch:4d} loss {tl:.4f} val {vl:.4f} acc {acc:.4f} "
                f"acc_binding {acc_b:.4f} sep {sep:.3f} ({rec.wall_s:.0f} s)",
                file=sys.stderr,
                flush=True,
            )
        if elapsed >= config.max_time_s:
            stop = "max_time_s"
            break
        if since_loss >= config.patience and (
            not config.sep_cases or since_sep >= config.patience
        ):
            stop = "patience"
            break
    wall = time.perf_counter() - t0
    log.update({"best_epoch": best_ep, "stop_reason": stop, "wall_s": wall})
    # Re-stamp the kept model with the whole training record.
    best_net, best_meta = load_model(out / "model.pt")
    best_meta.update({"training": {k: v for k, v in log.items() if k != "epochs"}})
    save_model(out / "model.pt", best_net, best_meta)
    (out / "train_log.json").write_text(json.dumps(json_safe(log), indent=2))
    plot_curves(log, out / "learning_curves.png")
    return TrainResult(
        out / "model.pt", best_ep, best_rec, float(log["greedy_sep_rate"]), epoch, wall, stop
    )


def reproduction_check(
    model_path: str | Path,
    family: str = "paper",
    count: int = 20,
    seed: int = 4242,
    rho_over_delta: float = 0.55,
) -> dict:
    """Numbers a model must reproduce: decisions hash and Algorithm 1 separations.

    On ``count`` generated ``family`` conflicts (``seed``) with both radii
    ``rho_over_delta * delta``: the sha256 of the (count, N+1) int64 decisions of the
    ``lstm`` policy, and how many of the cases the ``lstm`` pipeline separates.
    """
    from l2f_core.model import DoubleIntegrator
    from l2f_deconflict.lstm_policy import LstmPolicy
    from l2f_deconflict.registry import make_pipeline
    from l2f_deconflict.scenarios import generate

    s = generate(family, count, seed).with_rho_over_delta(rho_over_delta)
    pol = LstmPolicy(model_path)
    d = np.stack([pol.decide(s.case(i)) for i in range(s.n_cases)]).astype(np.int64)
    pipe = make_pipeline("lstm", DoubleIntegrator(dt=s.dt), model_path=model_path)
    n_sep = sum(bool(pipe.resolve(s.case(i)).separated) for i in range(s.n_cases))
    return {
        "family": family,
        "count": count,
        "seed": seed,
        "rho_over_delta": rho_over_delta,
        "decisions_sha256": hashlib.sha256(d.tobytes()).hexdigest(),
        "n_separated": int(n_sep),
    }


def ship_model(model_file: str | Path, dest: str | Path, extra: dict | None = None) -> Path:
    """Copy a trained model to ``dest`` (a ``.pt`` path) and write its ``.json`` record.

    The record holds the sha256 and size of the file, its config and meta (data,
    training), the :func:`reproduction_check` numbers and ``extra`` (e.g. held-out
    separation rates). Returns the JSON path.
    """
    import shutil

    dest = Path(dest)
    dest.parent.mkdir(parents=True, exist_ok=True)
    shutil.copyfile(model_file, dest)
    net, meta = load_model(dest)
    record = {
        "file": dest.name,
        "sha256": hashlib.sha256(dest.read_bytes()).hexdigest(),
        "size_bytes": dest.stat().st_size,
        "config": net.config.to_dict(),
        "n_parameters": n_parameters(net),
        "meta": meta,
        "reproduction_check": reproduction_check(dest),
        **(extra or {}),
    }
    out = dest.with_suffix(".json")
    out.write_text(json.dumps(json_safe(record), indent=2))
    return out
