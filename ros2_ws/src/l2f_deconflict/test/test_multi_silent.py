"""A peer gone silent stays an obstacle (multi/silent.py): its path, until it is heard."""

from __future__ import annotations

import numpy as np
import pytest

from l2f_deconflict.multi import MultiAgent, MultiConfig
from l2f_deconflict.multi.silent import path_points, silent_obstacles
from l2f_deconflict.protocol import EventCode, LookAheadData, Source

DT = 0.1
N = 40


def _line(start, velocity, n=N):
    t = DT * np.arange(n + 1)[:, None]
    v = np.asarray(velocity, dtype=float)
    return np.hstack([np.asarray(start, dtype=float) + t * v, np.tile(v, (n + 1, 1))])


def _hover(point, t0):
    states = _line(point, [0, 0, 0])
    return LookAheadData(2, 0, 1, Source.PLAN, t0, DT, 0.19, 0.5, states, states[:, 0:3])


def test_path_points_lie_at_most_spacing_apart_through_every_sample():
    rest = np.tile([1, 0.5, 1, 0, 0, 0], (5, 1))
    states = np.vstack([_line([0, 0, 1], [1.0, 0.5, 0], 10), rest])
    pts = path_points(states, 0.04)
    assert np.max(np.abs(np.diff(pts, axis=0))) <= 0.04 + 1e-12
    gaps = np.abs(pts[None, :, :] - states[:, None, 0:3]).max(axis=2).min(axis=1)
    assert gaps.max() < 1e-12  # every sample is a point
    assert len(path_points(states[-5:], 0.04)) == 1  # a hover is one point
    obstacles = silent_obstacles({7: _hover([1, 2, 3], 0.0)}, N + 1, 0.04)
    assert obstacles.ids.tolist() == [7] and np.all(obstacles.states[0, :, 0:3] == [1, 2, 3])
    with pytest.raises(ValueError, match="spacing"):
        path_points(states, 0.0)


POINT = [2.0, 0.0, 1.0]
"""Where peer 2 hovers: on UAS 1's plan, which gets there at 6 s."""


def _fly(silent_from: int, heard_again: int | None = None, silent_after_s: float = 1.0):
    """UAS 1 plans through where peer 2 (ranked lower) hovers; it sends until ``silent_from``.

    On its plan, not a lane beside it (``lanes=False``), so the UAS would pass through
    the point if nothing kept it away.
    """
    cfg = MultiConfig(uas_id=1, priority=1, lanes=False, silent_after_s=silent_after_s)
    agent = MultiAgent(cfg)
    agent.set_plan(0.0, DT, _line([-1.0, 0.0, 1.0], [0.5, 0, 0], 80), 0.19)
    flown = []
    for m in range(90):
        now = DT * m
        if m < silent_from:
            agent.on_lookahead(_hover(POINT, now), now)
        elif heard_again is not None and m >= heard_again:
            agent.on_lookahead(_hover([5.0, 5.0, 1.0], now), now)
        agent.tick(now)
        flown.append(agent.setpoint(now).position)
    return agent, np.array(flown)


def test_a_silent_peer_is_avoided_where_it_may_be_until_it_is_heard_elsewhere():
    # The peer falls silent at 0.5 s, before the point is in the UAS' window (4 s); its
    # look-ahead expires at 1 s and it counts as silent at 1.5 s: what keeps the UAS away
    # at 6 s is the silent path.
    point = np.array(POINT)
    forgot, flown = _fly(silent_from=5, silent_after_s=0.0)
    assert np.abs(flown - point).max(axis=1).min() < forgot.config.delta  # flown into
    agent, flown = _fly(silent_from=5)
    assert agent.stats[EventCode.PEER_EXPIRED.value] == 1
    gap = np.abs(flown - point).max(axis=1).min()
    assert gap >= agent.config.delta, gap
    assert agent.stats["adopted"] > 0 and agent.stats["uncleared"] == 0
    # Heard again far away, it is a peer there and no longer an obstacle on the path,
    # and the UAS reaches its goal.
    agent, flown = _fly(silent_from=5, heard_again=20)
    _, _, obstacles, _, high = agent.obstacles(DT * 89)
    assert obstacles.ids.tolist() == [2] and not high[0]  # ranked as a peer again
    assert np.allclose(obstacles.states[0, :, 0:3], [5.0, 5.0, 1.0])
    assert np.abs(flown[-1] - [3.0, 0.0, 1.0]).max() < 0.05
