"""The multi-UAS method in the CA-MPC nodes over DDS: an 8-UAS circle swap, closed loop.

``./l2f sim circle_swap --set n=8 --method multi --compose --uas-per-host 8 --no-viz``:
every CA-MPC node runs :class:`l2f_deconflict.multi.MultiAgent` from the look-aheads on
the shared topic alone. The flight keeps delta (flown inf-norm separation from the
odometry in the bag) with no contact, no node sends a proposal or an outcome or asks the
conflict-resolution service, the nodes' revisions are in the bag, and every UAS ends in
its mission tube at its goal.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

pytestmark = [pytest.mark.system, pytest.mark.slow]

SIM = [sys.executable, "-m", "l2f_sim.sim_cli"]

ARGS = ["circle_swap", "--set", "n=8", "--method", "multi", "--compose", "--uas-per-host", "8"]


def _sim(args, env, timeout=120) -> subprocess.CompletedProcess:
    return subprocess.run(SIM + args, env=env, capture_output=True, text=True, timeout=timeout)


def _final_offsets(out: Path) -> dict[int, tuple[float, float]]:
    """UAS id -> (inf-norm distance of its last odometry from its plan's goal, tube radius) [m]."""
    from l2f_sim.bag import l2f_typestore, read_bag

    plan = np.load(out / "plan.npz")
    store = l2f_typestore()
    offsets = {}
    for i, uas in enumerate(plan["uas_ids"]):
        odom = [m.msg for m in read_bag(out / "bag", store, [f"/uas_{uas}/odom"])]
        p = odom[-1].pose.pose.position
        gap = np.abs(np.array([p.x, p.y, p.z]) - plan["positions"][i, -1]).max()
        offsets[int(uas)] = (float(gap), float(plan["rho"][i]))
    return offsets


def test_multi_nodes_keep_delta_in_an_8_uas_circle_swap_over_dds(tmp_path, ros_env):
    from l2f_sim.fleet import CA_MPC, executable_installed

    if not executable_installed(*CA_MPC):
        pytest.skip("l2f_deconflict's ca_mpc_node is not installed")
    out = tmp_path / "run"
    done = _sim(ARGS + ["--no-viz", "--out", str(out)], ros_env)
    assert done.returncode == 0, done.stdout + done.stderr
    report = json.loads((out / "report.json").read_text())
    assert report["outcome"] == "completed", report["message"]
    assert report["ca_mpc_active"] and report["plan"]["conflicts"]
    assert report["deconfliction"]["ca_mpc"]["method"] == "multi"
    assert sum("uas_host" in n for n in report["nodes"]) == 1
    m = report["metrics"]
    counts = m["event_counts"]
    # The nodes revised (their adoptions are events) from look-aheads alone.
    assert counts.get("resolved", 0) >= 1, counts
    assert not {"proposal_sent", "decisions", "fallback_policy", "exchange_timeout"} & set(
        counts
    ), counts
    topics = m["topic_counts"]
    assert topics.get("/l2f/resolution/proposal", 0) == 0, topics
    assert topics.get("/l2f/resolution/outcome", 0) == 0, topics
    uas_ids = [str(u) for u in report["plan"]["uas_ids"]]
    assert all(m["lookahead_counts"].get(u, 0) >= 30 for u in uas_ids), m["lookahead_counts"]
    # Separation kept, nothing touched, and every UAS at its goal, inside its tube.
    assert m["min_separation_m"] >= report["delta_m"], m["pairs"]
    assert m["collisions"] == []
    offsets = _final_offsets(out)
    assert all(gap <= rho for gap, rho in offsets.values()), offsets
