"""The lockstep fleet's Python API: keyword arguments in, frozen result objects out."""

import dataclasses
import json

import pytest

from l2f_sim.lockstep.api import FleetResult, fly_fleet

pytestmark = pytest.mark.fleet


def test_one_call_returns_the_results_that_fleet_json_holds(tmp_path):
    results = fly_fleet("circle_swap:n=4", methods="none,orca", seeds=2, out=tmp_path)
    assert list(results) == ["none", "orca"]
    none, orca = results["none"], results["orca"]
    assert isinstance(orca, FleetResult) and orca.out == tmp_path / "orca"
    assert len(orca.runs) == 2 and [r.seed for r in orca.runs] == [0, 1]
    assert orca.to_dict() == json.loads((tmp_path / "orca" / "fleet.json").read_text())
    assert all(r.flown.is_file() for r in orca.runs)
    # Plans flown as they are meet in the centre; ORCA keeps them apart.
    assert none.separated == 0 and none.min_separation_m < 0.1 <= orca.min_separation_m
    assert orca.separated == 2 and not none.runs[0].keeps(0.1)
    assert repr(orca).startswith("FleetResult(orca, circle_swap:n=4: 2/2 keep 0.1 m, 2/2 reach")
    with pytest.raises(dataclasses.FrozenInstanceError):
        orca.runs[0].seed = 5


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"methods": ("orca", "nope")}, "--method"),
        ({"seeds": 0}, "--seeds"),
        ({"seeds": 1.5}, "--seeds"),
        ({"loss": 1.0}, "--loss"),
        ({"delay_ms": float("nan")}, "--delay-ms"),
        ({"workers": 0}, "--workers"),
    ],
)
def test_bad_arguments_raise_naming_the_field_and_write_nothing(tmp_path, kwargs, field):
    out = tmp_path / "never"
    with pytest.raises(ValueError, match=field):
        fly_fleet("circle_swap:n=4", out=out, **kwargs)
    assert not out.exists()
