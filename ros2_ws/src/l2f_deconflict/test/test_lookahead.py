"""Look-ahead windows, resampling, the priority rule and peer expiry."""

from __future__ import annotations

import numpy as np
import pytest

from l2f_deconflict.lookahead import PeerRecord, PeerTable, Window, cut_window, resample, yields_to


def _line(k: int) -> np.ndarray:
    """K states moving at 1 m/s along x, one per 0.1 s."""
    t = 0.1 * np.arange(k)
    return np.column_stack([t, np.zeros(k), np.ones(k), np.ones(k), np.zeros(k), np.zeros(k)])


def test_window_starts_at_the_step_boundary_before_now():
    states = _line(100)
    w = cut_window(states, t0=10.0, dt=0.1, now=10.0 + 2.37, horizon=40)
    assert w.first_step == 23
    assert w.t0 == pytest.approx(12.3)
    np.testing.assert_array_equal(w.states, states[23:64])


def test_window_before_start_holds_the_first_state_and_after_end_hovers():
    states = _line(50)
    before = cut_window(states, t0=5.0, dt=0.1, now=1.0, horizon=10)
    assert before.first_step == 0
    np.testing.assert_array_equal(before.states, states[:11])
    late = cut_window(states, t0=0.0, dt=0.1, now=4.5, horizon=10)
    assert late.states.shape == (11, 6)
    np.testing.assert_array_equal(late.states[5:, 0:3], np.repeat(states[-1:, 0:3], 6, axis=0))
    assert np.all(late.states[5:, 3:6] == 0.0)


def test_resample_is_exact_on_a_linear_trajectory():
    states = _line(41)
    w = Window(t0=3.0, dt=0.1, states=states, first_step=0)
    out = resample(w, t0=3.05, dt=0.1, steps=20)
    np.testing.assert_allclose(out[:, 0], 0.05 + 0.1 * np.arange(21), atol=1e-12)


def test_priority_rule_is_antisymmetric_and_breaks_ties_by_id():
    assert yields_to(1, 5, 2, 3) and not yields_to(2, 3, 1, 5)
    assert yields_to(4, 1, 4, 2) and not yields_to(4, 2, 4, 1)
    with pytest.raises(ValueError, match="itself"):
        yields_to(1, 3, 1, 3)


def test_peer_table_keeps_the_newest_and_expires_silent_peers():
    table = PeerTable()
    w0 = Window(t0=0.0, dt=0.1, states=_line(5), first_step=0)
    w1 = Window(t0=0.1, dt=0.1, states=_line(5), first_step=0)
    assert table.update(2, PeerRecord(w1, 1, 0.05, sequence=7, expires_at=0.6))
    assert not table.update(2, PeerRecord(w0, 1, 0.05, sequence=6, expires_at=0.5))
    assert table.items()[0][1].sequence == 7
    assert table.expire(0.55) == []
    assert table.expire(0.61) == [2] and len(table) == 0


def test_bad_window_input_names_the_problem():
    with pytest.raises(ValueError, match="shape"):
        cut_window(np.zeros((5, 3)), 0.0, 0.1, 0.0, 4)
    with pytest.raises(ValueError, match="horizon"):
        cut_window(_line(5), 0.0, 0.1, 0.0, 0)
