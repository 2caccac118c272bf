"""CR-S dataset: resumable shards, MILP labels, validation of the configuration."""

import json

import numpy as np
import pytest

from l2f_core.geometry import face_margins
from l2f_core.model import DoubleIntegrator
from l2f_deconflict.dataset import (
    DatasetConfig,
    build_dataset,
    load_split,
    read_shard,
    shard_path,
)
from l2f_deconflict.dataset_cli import main as dataset_main
from l2f_deconflict.milp import prune, solve_milp

MODEL = DoubleIntegrator()
# Two families, two shards of two pairs: the round-robin family assignment is exercised.
CFG = DatasetConfig(families=("crossing", "head_on"), n_train=4, n_test=0, seed=3,
                    shard_size=2)  # fmt: skip


@pytest.fixture(scope="module")
def full(tmp_path_factory):
    root = tmp_path_factory.mktemp("ds_full")
    rep = build_dataset(root, CFG, workers=1, progress=False)
    return root, rep


def test_build_records_status_and_families(full):
    root, rep = full
    assert rep.complete and rep.shards_built == 2 and rep.pairs_labelled == 4
    assert sum(rep.status_counts["train"].values()) == 4
    s = load_split(root, "train")
    assert list(s.family) == ["crossing", "head_on"] * (s.n_samples // 2)
    assert s.labels.shape == (s.n_samples, 41) and s.z.shape == (s.n_samples, 41, 3)
    shard = read_shard(shard_path(root, "train", 0))
    assert shard["attempt_status"].shape == (2,) and shard["family_seed"].dtype == np.int64
    manifest = json.loads((root / "manifest.json").read_text())
    assert manifest["config"]["rho"] == 0.055 and manifest["config"]["delta"] == 0.1


def test_interrupted_build_resumes_to_the_same_shards(full, tmp_path):
    root_a, _ = full
    rep1 = build_dataset(tmp_path, CFG, workers=1, progress=False, max_shards=1)
    assert rep1.shards_built == 1 and not rep1.complete
    assert not shard_path(tmp_path, "train", 1).exists()
    # A half-copied shard (as left by a copy, not by our atomic writes) is rebuilt.
    good = shard_path(root_a, "train", 1).read_bytes()
    shard_path(tmp_path, "train", 1).write_bytes(good[: len(good) // 3])
    rep2 = build_dataset(tmp_path, CFG, workers=1, progress=False)
    assert rep2.shards_skipped == 1 and rep2.shards_built == 1 and rep2.complete
    for j in range(2):
        a = read_shard(shard_path(root_a, "train", j))
        b = read_shard(shard_path(tmp_path, "train", j))
        for key in ("x1", "x2", "labels", "binding", "family", "family_seed", "status"):
            np.testing.assert_array_equal(a[key], b[key], err_msg=f"shard {j} key {key}")
    # A rerun of a complete folder labels nothing.
    rep3 = build_dataset(tmp_path, CFG, workers=1, progress=False)
    assert rep3.shards_built == 0 and rep3.pairs_labelled == 0


def test_labels_are_the_milps_faces_and_hold_on_its_trajectories(full):
    root, _ = full
    s = load_split(root, "train")
    mcfg = CFG.milp_config()
    for i in range(s.n_samples):
        case = s.case(i)
        res = solve_milp(case, MODEL, config=mcfg)
        assert res.feasible
        np.testing.assert_array_equal(s.labels[i], res.decisions)
        np.testing.assert_array_equal(s.binding[i], ~prune(case, MODEL).guaranteed)
        # Every labelled face is satisfied by the MILP's own separating trajectories,
        # binding step or not: the labels are a separating decision sequence.
        z = res.states1[:, 0:3] - res.states2[:, 0:3]
        m = face_margins(z, case.delta)[np.arange(41), s.labels[i]]
        assert np.all(m >= -1e-6), m.min()
        assert s.binding[i].any()  # a conflict needs a decision somewhere


def test_manifest_mismatch_and_bad_config(full):
    root, _ = full
    with pytest.raises(ValueError, match="another configuration"):
        build_dataset(root, DatasetConfig(families=("crossing",), n_train=4, n_test=0,
                                          shard_size=2), progress=False)  # fmt: skip
    with pytest.raises(ValueError, match="family"):
        DatasetConfig(families=("nope",))
    with pytest.raises(ValueError, match="shard_size"):
        DatasetConfig(shard_size=0)
    with pytest.raises(ValueError, match="delta"):
        DatasetConfig(delta=0.2)
    with pytest.raises(ValueError, match="workers"):
        build_dataset(root, CFG, workers=0)
    with pytest.raises(ValueError, match="no sample"):
        load_split(root, "test")


def test_cli_exit_codes(tmp_path, capsys):
    assert dataset_main(["--family", "nope", "--out", str(tmp_path / "x")]) == 2
    assert "family" in capsys.readouterr().err
    out = tmp_path / "cli"
    rc = dataset_main(["--family", "crossing", "--train", "1", "--test", "1", "--shard-size",
                       "1", "--out", str(out), "--workers", "1", "--no-progress"])  # fmt: skip
    assert rc == 0
    rec = json.loads(next(out.glob("build-*.json")).read_text())
    assert rec["pairs_labelled"] == 2 and rec["samples_per_s"] > 0
    assert "pairs/s" in capsys.readouterr().out
