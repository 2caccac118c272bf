"""Training and test sets of the learned conflict resolution (CR-S): pairs labelled by the MILP.

The paper (Sec. "Learning-based conflict resolution"): the LSTM maps the planned difference
trajectory ``z = p1 - p2`` (N+1 = 41 steps) to one face ``d_k`` per step, learned from
the binaries ``b`` of the centralised MILP (eq. CentralMILP) translated into decisions;
14 K training and 10 K test conflicting pairs; ``delta = 0.1`` m, training ``rho = 0.055`` m.

What this module does:

* pairs come from :func:`l2f_deconflict.scenarios.generate` (one or several families);
  the tube radius of both UAS is overridden with ``DatasetConfig.rho``;
* each pair is labelled by :func:`l2f_deconflict.milp.solve_milp` (default objective
  ``INPUT_L1``: the smallest joint manoeuvre, so a label is a deterministic function of
  the pair, not the first vertex HiGHS met) under a time limit;
* label of a step = ``MilpResult.decisions``: at a step with binaries, among the faces
  with ``b = 1`` the one of largest margin ``g^i - H^i z'_k`` of the MILP's own
  re-simulated ``z'_k``; at a step whose only possible face was imposed (no binary),
  that face (it is the only one that can hold); at a step that the tube boxes alone
  prove separated (no row, no binary: the decision cannot matter there), the face of
  largest margin of ``z'_k``. The mask ``binding`` (True at steps with binaries or an
  imposed face) tells the two kinds apart, so accuracy can be reported on the steps
  where the decision matters;
* pairs without a MILP solution (``INFEASIBLE``, ``TIME_LIMIT`` without incumbent,
  ``FAILED``) are skipped and counted per status; ``FEASIBLE`` (time limit with an
  incumbent: separating, maybe not minimal) is kept and recorded as such.

Storage (one folder): ``manifest.json`` (the :class:`DatasetConfig`, checked on every
rerun) and shards ``train-00000.npz``, ``test-00000.npz``, ... of up to ``shard_size``
*attempted* pairs each, written atomically (temporary file + rename). A rerun skips every
shard that is complete and loads, so an interrupted run resumes at the first missing
shard; shard ``j`` of a split is a pure function of (config, split, j), so the resumed
set equals an uninterrupted one. Shards are built in an order that advances both splits
in proportion, so a run stopped early (``max_shards``, or a kill) leaves a usable
training set and test set (:func:`load_split` with ``allow_partial``).

Each shard holds, for its K kept samples: ``x1``, ``x2`` (K, N+1, 6) float64, ``labels``
(K, N+1) int8, ``binding`` (K, N+1) bool, ``rho1``, ``rho2`` (K,), ``family`` (K,) str,
``family_seed`` (K,) int64 (the seed given to the generator), ``family_index`` (K,) int64
(index in that generated set), ``status`` (K,) str, ``milp_time_s`` (K,), ``n_binaries``
(K,); for all P attempted pairs ``attempt_status`` (P,) str and ``attempt_time_s`` (P,);
scalars ``dt``, ``delta``.
"""

from __future__ import annotations

import dataclasses
import json
import sys
import time
import zipfile
from collections import Counter
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from l2f_core.files import atomic_savez
from l2f_core.model import DoubleIntegrator
from l2f_deconflict.case import ConflictCase
from l2f_deconflict.milp import MilpConfig, MilpObjective, prune, solve_milp
from l2f_deconflict.scenarios import family_config, generate

DATASET_FORMAT = "l2f-crs-dataset"
DATASET_VERSION = 1
SPLITS = ("train", "test")
_SPLIT_ID = {"train": 0, "test": 1}


@dataclass(frozen=True)
class DatasetConfig:
    """What a dataset folder holds; every field is recorded in ``manifest.json``.

    Attributes
    ----------
    families : tuple of str
        Scenario families (:data:`l2f_deconflict.scenarios.FAMILIES`); sample ``i`` of a
        shard comes from ``families[i % len(families)]``.
    n_train, n_test : int
        Pairs attempted per split (kept samples = attempted - skipped).
    seed : int
        Base seed; shard seeds derive from (seed, split, shard, family).
    shard_size : int
        Attempted pairs per shard file.
    rho : float
        Tube radius of both UAS while labelling [m] (paper: 0.055).
    delta : float
        Minimum separation [m] (paper: 0.1); must equal every family's delta.
    milp_time_limit : float
        HiGHS time limit per pair [s].
    milp_objective : MilpObjective
        Objective L of the labelling MILP.
    u_max, v_max : float
        Model bounds [m/s^2, m/s].
    """

    families: tuple[str, ...] = ("paper",)
    n_train: int = 14000
    n_test: int = 10000
    seed: int = 0
    shard_size: int = 500
    rho: float = 0.055
    delta: float = 0.1
    milp_time_limit: float = 10.0
    milp_objective: MilpObjective = MilpObjective.INPUT_L1
    u_max: float = 5.9
    v_max: float = 2.0

    def __post_init__(self) -> None:
        fams = (self.families,) if isinstance(self.families, str) else tuple(self.families)
        if not fams:
            raise ValueError("families must name at least one family, got ()")
        for f in fams:
            cfg = family_config(f)  # raises ValueError naming the family
            if abs(cfg.delta - float(self.delta)) > 1e-12:
                raise ValueError(
                    f"family {f!r} has delta {cfg.delta!r}, the dataset delta is {self.delta!r}"
                )
        object.__setattr__(self, "families", tuple(str(f) for f in fams))
        for name in ("n_train", "n_test", "seed"):
            v = getattr(self, name)
            if int(v) != v or v < 0:
                raise ValueError(f"{name} must be an int >= 0, got {v!r}")
            object.__setattr__(self, name, int(v))
        if int(self.shard_size) != self.shard_size or self.shard_size < 1:
            raise ValueError(f"shard_size must be an int >= 1, got {self.shard_size!r}")
        object.__setattr__(self, "shard_size", int(self.shard_size))
        for name in ("rho", "delta", "milp_time_limit", "u_max", "v_max"):
            v = float(getattr(self, name))
            if not np.isfinite(v) or v <= 0.0:
                raise ValueError(f"{name} must be finite and > 0, got {v!r}")
            object.__setattr__(self, name, v)
        if not isinstance(self.milp_objective, MilpObjective):
            object.__setattr__(self, "milp_objective", MilpObjective(self.milp_objective))

    def to_dict(self) -> dict:
        """JSON-ready dict (the manifest's ``config``)."""
        d = dataclasses.asdict(self)
        d["families"] = list(self.families)
        d["milp_objective"] = self.milp_objective.value
        return d

    @classmethod
    def from_dict(cls, d: dict) -> DatasetConfig:
        """Inverse of :meth:`to_dict`."""
        d = dict(d)
        d["families"] = tuple(d["families"])
        return cls(**d)

    def n_pairs(self, split: str) -> int:
        """Pairs attempted in ``split``."""
        return self.n_train if _split(split) == "train" else self.n_test

    def n_shards(self, split: str) -> int:
        """Shard files of ``split``."""
        return -(-self.n_pairs(split) // self.shard_size)

    def shard_sizes(self, split: str) -> list[int]:
        """Attempted pairs per shard of ``split``."""
        n = self.n_pairs(split)
        return [min(self.shard_size, n - j * self.shard_size) for j in range(self.n_shards(split))]

    def milp_config(self) -> MilpConfig:
        """The labelling MILP's settings."""
        return MilpConfig(objective=self.milp_objective, time_limit=self.milp_time_limit)

    def model(self) -> DoubleIntegrator:
        """The dynamics used for labelling (dt of the families, 0.1 s)."""
        return DoubleIntegrator(dt=family_config(self.families[0]).dt, u_max=self.u_max,
                                v_max=self.v_max)  # fmt: skip


def _split(split: str) -> str:
    if split not in _SPLIT_ID:
        raise ValueError(f"split must be one of {SPLITS}, got {split!r}")
    return split


def shard_path(root: str | Path, split: str, index: int) -> Path:
    """Path of shard ``index`` of ``split`` under ``root``."""
    return Path(root) / f"{_split(split)}-{int(index):05d}.npz"


def family_seed(config: DatasetConfig, split: str, shard: int, family_pos: int) -> int:
    """Generator seed of one family's pairs in one shard (independent streams per shard)."""
    ss = np.random.SeedSequence([config.seed, _SPLIT_ID[_split(split)], int(shard), family_pos])
    return int(ss.generate_state(1, dtype=np.uint32)[0])


# --------------------------------------------------------------------------- labelling


@dataclass(frozen=True)
class LabelledPair:
    """The MILP's verdict on one pair.

    Attributes
    ----------
    status : str
        :class:`~l2f_deconflict.milp.MilpStatus` value.
    labels : (N+1,) int8
        Face per step (module docstring); -1 without a solution.
    binding : (N+1,) bool
        Steps with binaries or an imposed face (the decision matters there).
    time_s : float
        MILP wall clock [s].
    n_binaries : int
        Binaries after pruning.
    """

    status: str
    labels: np.ndarray
    binding: np.ndarray
    time_s: float
    n_binaries: int


def label_case(case: ConflictCase, model: DoubleIntegrator, config: MilpConfig) -> LabelledPair:
    """Label one conflict with the centralised MILP (see the module docstring)."""
    res = solve_milp(case, model, config=config)
    binding = ~prune(case, model, sep_margin=config.sep_margin,
                     feas_margin=config.feas_margin).guaranteed  # fmt: skip
    return LabelledPair(
        status=res.status.value,
        labels=np.asarray(res.decisions, dtype=np.int8),
        binding=binding,
        time_s=float(res.solve_time_s),
        n_binaries=int(res.n_binaries),
    )


def _label_job(job):
    """Process-pool entry: job = (x1, x2, rho, delta, dt, u_max, v_max, milp_config dict)."""
    x1, x2, rho, delta, dt, u_max, v_max, mcfg = job
    model = DoubleIntegrator(dt=dt, u_max=u_max, v_max=v_max)
    case = ConflictCase(x1, x2, rho, rho, delta=delta, dt=dt)
    return label_case(case, model, MilpConfig(**mcfg))


def shard_pairs(config: DatasetConfig, split: str, shard: int):
    """The attempted pairs of one shard, in sample order.

    Returns
    -------
    dict with ``x1``, ``x2`` (P, N+1, 6), ``family`` (P,) str, ``family_seed`` (P,),
    ``family_index`` (P,), ``dt``, ``delta``.
    """
    size = config.shard_sizes(split)[shard]
    fams = config.families
    pos = np.arange(size) % len(fams)
    x1 = x2 = None
    fam_col = np.empty(size, dtype=object)
    seed_col = np.zeros(size, dtype=np.int64)
    idx_col = np.zeros(size, dtype=np.int64)
    dt = None
    for f, name in enumerate(fams):
        where = np.flatnonzero(pos == f)
        if where.size == 0:
            continue
        seed = family_seed(config, split, shard, f)
        s = generate(name, int(where.size), seed)
        if x1 is None:
            n1 = s.x1.shape[1]
            x1 = np.empty((size, n1, 6))
            x2 = np.empty((size, n1, 6))
            dt = s.dt
        x1[where], x2[where] = s.x1, s.x2
        fam_col[where] = name
        seed_col[where] = seed
        idx_col[where] = np.arange(where.size)
    return {
        "x1": x1,
        "x2": x2,
        "family": fam_col.astype(str),
        "family_seed": seed_col,
        "family_index": idx_col,
        "dt": float(dt),
        "delta": config.delta,
    }


SHARD_KEYS = (
    "x1", "x2", "labels", "binding", "rho1", "rho2", "family", "family_seed", "family_index",
    "status", "milp_time_s", "n_binaries", "attempt_status", "attempt_time_s", "dt", "delta",
)  # fmt: skip


def read_shard(path: str | Path) -> dict[str, np.ndarray]:
    """Load one shard; ``ValueError`` naming the file if it is unreadable or incomplete."""
    path = Path(path)
    try:
        with np.load(path, allow_pickle=False) as z:
            data = {k: z[k] for k in z.files}
    except (OSError, ValueError, zipfile.BadZipFile, EOFError) as exc:
        raise ValueError(f"shard {path}: unreadable ({exc})") from None
    missing = [k for k in SHARD_KEYS if k not in data]
    if missing:
        raise ValueError(f"shard {path}: missing keys {missing}")
    k = data["labels"].shape[0]
    if data["x1"].shape[0] != k or data["binding"].shape != data["labels"].shape:
        raise ValueError(f"shard {path}: inconsistent sample counts")
    return data


def build_shard(config: DatasetConfig, split: str, shard: int, pool=None, on_pair=None):
    """Generate and label one shard.

    Parameters
    ----------
    pool : multiprocessing.Pool, optional
        Labelling processes (None: this process).
    on_pair : callable, optional
        Called once per labelled pair (progress bars).

    Returns
    -------
    (list of LabelledPair, dict of the pairs of :func:`shard_pairs`)
    """
    pairs = shard_pairs(config, split, shard)
    mcfg = dataclasses.asdict(config.milp_config())
    mcfg["objective"] = config.milp_objective
    jobs = [
        (pairs["x1"][i], pairs["x2"][i], config.rho, config.delta, pairs["dt"], config.u_max,
         config.v_max, mcfg)
        for i in range(pairs["x1"].shape[0])
    ]  # fmt: skip
    results = map(_label_job, jobs) if pool is None else pool.imap(_label_job, jobs, chunksize=1)
    out = []
    for r in results:
        out.append(r)
        if on_pair is not None:
            on_pair()
    return out, pairs


def _shard_arrays(config: DatasetConfig, labelled, pairs) -> dict:
    status = np.array([r.status for r in labelled])
    keep = np.array([r.labels[0] >= 0 for r in labelled], dtype=bool)
    n1 = pairs["x1"].shape[1]
    kept = [r for r, k in zip(labelled, keep) if k]
    k = len(kept)
    return {
        "x1": pairs["x1"][keep],
        "x2": pairs["x2"][keep],
        "labels": np.array([r.labels for r in kept], dtype=np.int8).reshape(k, n1),
        "binding": np.array([r.binding for r in kept], dtype=bool).reshape(k, n1),
        "rho1": np.full(k, config.rho),
        "rho2": np.full(k, config.rho),
        "family": pairs["family"][keep],
        "family_seed": pairs["family_seed"][keep],
        "family_index": pairs["family_index"][keep],
        "status": status[keep],
        "milp_time_s": np.array([r.time_s for r in kept], dtype=float),
        "n_binaries": np.array([r.n_binaries for r in kept], dtype=np.int64),
        "attempt_status": status,
        "attempt_time_s": np.array([r.time_s for r in labelled], dtype=float),
        "dt": np.float64(pairs["dt"]),
        "delta": np.float64(pairs["delta"]),
    }


@dataclass(frozen=True)
class BuildReport:
    """What one :func:`build_dataset` call did.

    Attributes
    ----------
    shards_built, shards_skipped : int
        Shards labelled by this call, and complete shards found and kept.
    pairs_labelled : int
        Pairs sent to the MILP by this call.
    wall_s : float
        Wall clock of this call [s].
    samples_per_s : float
        ``pairs_labelled / wall_s`` (nan when nothing was built).
    status_counts : dict
        Per split, MILP status -> count over all shards present.
    complete : bool
        Every shard of every split exists.
    """

    shards_built: int
    shards_skipped: int
    pairs_labelled: int
    wall_s: float
    samples_per_s: float
    status_counts: dict
    complete: bool


def _write_manifest(root: Path, config: DatasetConfig) -> None:
    manifest = root / "manifest.json"
    want = {"format": DATASET_FORMAT, "version": DATASET_VERSION, "config": config.to_dict()}
    if manifest.exists():
        try:
            have = json.loads(manifest.read_text())
        except json.JSONDecodeError as exc:
            raise ValueError(f"{manifest}: not JSON ({exc})") from None
        if have.get("config") != want["config"] or have.get("format") != DATASET_FORMAT:
            raise ValueError(
                f"{manifest} was written for another configuration ({have.get('config')}); "
                f"this run asks for {want['config']}: use another --out folder"
            )
        return
    manifest.write_text(json.dumps(want, indent=2, sort_keys=True))


def build_dataset(
    root: str | Path,
    config: DatasetConfig,
    *,
    workers: int = 2,
    progress: bool = True,
    max_shards: int | None = None,
) -> BuildReport:
    """Generate, label and store every missing shard of both splits (resumable).

    Parameters
    ----------
    root : path
        Output folder (created).
    config : DatasetConfig
        What to build; must match ``manifest.json`` if the folder already has one.
    workers : int
        Labelling processes (1: in this process).
    progress : bool
        tqdm bar (samples, rate and ETA) on stderr.
    max_shards : int, optional
        Stop after building this many shards (an interruption, for tests and for
        sharing a busy machine); a later call resumes.

    Returns
    -------
    BuildReport
    """
    from tqdm import tqdm

    if int(workers) != workers or workers < 1:
        raise ValueError(f"workers must be an int >= 1, got {workers!r}")
    root = Path(root)
    root.mkdir(parents=True, exist_ok=True)
    _write_manifest(root, config)
    todo, skipped = [], 0
    for split in SPLITS:
        for j in range(config.n_shards(split)):
            p = shard_path(root, split, j)
            if p.exists():
                try:
                    read_shard(p)
                    skipped += 1
                    continue
                except ValueError:
                    p.unlink()  # truncated or foreign: rebuild it
            todo.append((split, j))
    # Both splits advance together (shard j of a split at fraction j / n_shards), so a run
    # stopped early still holds training and test shards in proportion.
    todo.sort(key=lambda sj: ((sj[1] + 0.5) / config.n_shards(sj[0]), _SPLIT_ID[sj[0]]))
    if max_shards is not None:
        todo = todo[: int(max_shards)]
    total = sum(config.shard_sizes(s)[j] for s, j in todo)
    pool = None
    if workers > 1 and todo:
        import multiprocessing as mp

        pool = mp.get_context("spawn").Pool(int(workers))
    t0 = time.perf_counter()
    done = 0
    bar = tqdm(total=total, desc="MILP labels", unit="pair", disable=not progress,
               file=sys.stderr, smoothing=0.05)  # fmt: skip
    try:
        for split, j in todo:
            labelled, pairs = build_shard(config, split, j, pool, lambda: bar.update(1))
            atomic_savez(
                shard_path(root, split, j), _shard_arrays(config, labelled, pairs), compressed=True
            )
            done += len(labelled)
    finally:
        bar.close()
        if pool is not None:
            pool.terminate()
            pool.join()
    wall = time.perf_counter() - t0
    counts = {}
    complete = True
    for split in SPLITS:
        c = Counter()
        for j in range(config.n_shards(split)):
            p = shard_path(root, split, j)
            if not p.exists():
                complete = False
                continue
            c.update(str(s) for s in read_shard(p)["attempt_status"])
        counts[split] = dict(sorted(c.items()))
    report = BuildReport(
        shards_built=len(todo),
        shards_skipped=skipped,
        pairs_labelled=done,
        wall_s=wall,
        samples_per_s=done / wall if done and wall > 0 else float("nan"),
        status_counts=counts,
        complete=complete,
    )
    return report


# --------------------------------------------------------------------------- loading


@dataclass(frozen=True, eq=False)
class LabelledSet:
    """Kept samples of one split, concatenated in shard order.

    Attributes
    ----------
    x1, x2 : (M, N+1, 6) float64
        Planned states [m, m/s, ENU].
    labels : (M, N+1) int64
        MILP faces 0..5.
    binding : (M, N+1) bool
        Steps where the decision matters (module docstring).
    rho1, rho2 : (M,) float64
        Tube radii used while labelling [m].
    family : (M,) str
        Scenario family of each sample.
    status : (M,) str
        MILP status of each sample.
    delta, dt : float
        Minimum separation [m] and step [s].
    """

    x1: np.ndarray
    x2: np.ndarray
    labels: np.ndarray
    binding: np.ndarray
    rho1: np.ndarray
    rho2: np.ndarray
    family: np.ndarray
    status: np.ndarray
    delta: float
    dt: float

    @property
    def n_samples(self) -> int:
        """Number of samples M."""
        return int(self.labels.shape[0])

    @property
    def z(self) -> np.ndarray:
        """(M, N+1, 3) planned differences ``p1 - p2`` [m] (the network's input)."""
        return self.x1[..., 0:3] - self.x2[..., 0:3]

    def case(self, i: int, rho: float | None = None) -> ConflictCase:
        """Sample ``i`` as a ConflictCase (both radii ``rho`` if given)."""
        r1 = self.rho1[i] if rho is None else rho
        r2 = self.rho2[i] if rho is None else rho
        return ConflictCase(self.x1[i], self.x2[i], float(r1), float(r2), self.delta, self.dt)

    def subset(self, index) -> LabelledSet:
        """Samples selected by ``index`` (slice, int array or bool mask)."""
        f = {k: getattr(self, k)[index] for k in
             ("x1", "x2", "labels", "binding", "rho1", "rho2", "family", "status")}  # fmt: skip
        return LabelledSet(delta=self.delta, dt=self.dt, **f)


def concat_sets(sets) -> LabelledSet:
    """One LabelledSet of several (e.g. the training splits of two dataset folders).

    Raises ``ValueError`` when the sets disagree on ``delta``, ``dt`` or the horizon.
    """
    sets = list(sets)
    if not sets:
        raise ValueError("concat_sets needs at least one set")
    first = sets[0]
    for s in sets[1:]:
        if (s.delta, s.dt, s.labels.shape[1]) != (first.delta, first.dt, first.labels.shape[1]):
            raise ValueError(
                f"cannot join sets with (delta, dt, N+1) = "
                f"{(s.delta, s.dt, s.labels.shape[1])} and "
                f"{(first.delta, first.dt, first.labels.shape[1])}"
            )
    keys = ("x1", "x2", "labels", "binding", "rho1", "rho2", "family", "status")
    joined = {k: np.concatenate([getattr(s, k) for s in sets]) for k in keys}
    return LabelledSet(delta=first.delta, dt=first.dt, **joined)


def read_manifest(root: str | Path) -> DatasetConfig:
    """The configuration recorded in ``root/manifest.json``."""
    path = Path(root) / "manifest.json"
    try:
        d = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise ValueError(f"{path}: not a dataset manifest ({exc})") from None
    if d.get("format") != DATASET_FORMAT:
        raise ValueError(f"{path}: format {d.get('format')!r}, expected {DATASET_FORMAT!r}")
    return DatasetConfig.from_dict(d["config"])


def load_split(root: str | Path, split: str, *, allow_partial: bool = False) -> LabelledSet:
    """All kept samples of ``split`` under ``root``.

    Raises
    ------
    ValueError
        For a missing or unreadable manifest or shard (unless ``allow_partial``, which
        skips missing shards), or a split without any sample.
    """
    config = read_manifest(root)
    parts = []
    for j in range(config.n_shards(split)):
        p = shard_path(root, split, j)
        if not p.exists():
            if allow_partial:
                continue
            raise ValueError(f"dataset {root}: shard {p.name} missing (run the build again)")
        parts.append(read_shard(p))
    parts = [p for p in parts if p["labels"].shape[0]]
    if not parts:
        raise ValueError(f"dataset {root}: split {split!r} holds no sample")

    def cat(key):
        return np.concatenate([p[key] for p in parts])

    return LabelledSet(
        x1=cat("x1"),
        x2=cat("x2"),
        labels=cat("labels").astype(np.int64),
        binding=cat("binding"),
        rho1=cat("rho1"),
        rho2=cat("rho2"),
        family=cat("family"),
        status=cat("status"),
        delta=float(parts[0]["delta"]),
        dt=float(parts[0]["dt"]),
    )
