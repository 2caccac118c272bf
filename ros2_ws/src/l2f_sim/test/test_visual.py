"""What the visualisation node draws: tube cubes, region boxes, thinned flown tracks."""

import numpy as np
import pytest

from l2f_planner.mission import load_mission
from l2f_sim.scenario import load_scenario
from l2f_sim.visual import FlownTrack, mission_regions, tube_centres, uas_colour


def test_tube_cubes_cover_the_inf_norm_tube_at_every_step():
    p = np.column_stack([np.linspace(0, 2, 41), np.zeros(41), np.ones(41)])
    c = tube_centres(p, 0.1)
    assert c.shape == (41, 3)
    # Every point within rho (inf-norm) of a plan step lies in one of the cubes.
    rng = np.random.default_rng(0)
    q = p[rng.integers(0, 41, 200)] + rng.uniform(-0.1, 0.1, (200, 3))
    assert np.all(np.min(np.max(np.abs(q[:, None] - c[None]), axis=-1), axis=1) <= 0.1)
    assert tube_centres(np.repeat(p, 3, axis=0), 0.1).shape == (41, 3)  # subsampled
    assert tube_centres(p, -0.01).shape == (0, 3)  # a plan that misses its mission
    with pytest.raises(ValueError, match="positions"):
        tube_centres(np.zeros((4, 2)), 0.1)


def test_regions_of_the_case_study_and_stable_colours():
    mission = load_mission(load_scenario("case_study_4uas").mission_path)
    regions = mission_regions(mission)
    assert {r.kind for r in regions} >= {"goal", "unsafe"}
    for r in regions:
        assert all(s > 0 for s in r.size)
    assert uas_colour(1) == uas_colour(9) and uas_colour(1) != uas_colour(2)


def test_flown_track_keeps_one_point_per_spacing():
    t = FlownTrack(spacing_m=0.045)  # every 5th sample of 1 cm steps
    kept = [t.add(k * 0.025, (0.01 * k, 0.0, 1.0)) for k in range(100)]
    assert sum(kept) == 20 and not t.add(9.9, (np.nan, 0, 0))
    with pytest.raises(ValueError, match="spacing_m"):
        FlownTrack(spacing_m=0.0)


def test_the_rviz_configuration_shows_every_uas_in_its_colour(tmp_path):
    import yaml

    from l2f_sim.rviz_config import rviz_config, write_rviz_config

    doc = rviz_config([3, 1], frame_id="world")
    manager = doc["Visualization Manager"]
    assert manager["Global Options"]["Fixed Frame"] == "world"
    paths = [d for d in manager["Displays"] if d["Class"] == "rviz_default_plugins/Path"]
    assert [d["Topic"]["Value"] for d in paths] == [
        "/uas_3/path/planned",
        "/uas_3/path/flown",
        "/uas_1/path/planned",
        "/uas_1/path/flown",
    ]
    # A UAS' two paths share its colour; two UAS differ.
    assert paths[0]["Color"] == paths[1]["Color"] != paths[2]["Color"]
    write_rviz_config(tmp_path / "l2f.rviz", [1, 2])
    assert yaml.safe_load((tmp_path / "l2f.rviz").read_text())["Panels"]
    for bad in ([], [0], [1, 1]):
        with pytest.raises(ValueError, match="uas_ids must be distinct positive ids"):
            rviz_config(bad)
