"""What a UAS agent sends and flies: its intended look-ahead and its setpoint.

:class:`IntendedOutputs` is the part that the pairwise :class:`~l2f_deconflict.protocol.
agent.ProtocolAgent` and the multi-UAS :class:`~l2f_deconflict.multi.MultiAgent` share: both
hold an :class:`~l2f_deconflict.protocol.grid.IntendedTrajectory` (``intended``), a config
with ``dt``, ``horizon``, ``priority`` and ``validity_s``, ``uas_id`` and a look-ahead
counter ``_sequence``.
"""

from __future__ import annotations

import numpy as np

from l2f_deconflict.protocol.grid import Setpoint, grid_index
from l2f_deconflict.protocol.messages import LookAheadData, Source


class IntendedOutputs:
    """The agent's look-ahead broadcast and setpoint, both from its intended trajectory."""

    def lookahead(self, now: float) -> LookAheadData | None:
        """Intended look-ahead of this UAS from the grid step at or before ``now``."""
        if self.intended is None:
            return None
        cfg = self.config
        k = grid_index(now, cfg.dt)
        ks = np.arange(k, k + cfg.horizon + 1)
        self._sequence += 1
        src = Source.REVISED if self.intended.revised_until >= k else Source.PLAN
        return LookAheadData(
            self.uas_id,
            int(cfg.priority),
            self._sequence,
            src,
            k * cfg.dt,
            cfg.dt,
            self.intended.plan.rho,
            cfg.validity_s,
            self.intended.at_steps(ks),
            self.intended.plan.at_steps(ks)[:, 0:3],
        )

    def setpoint(self, t: float) -> Setpoint | None:
        """Setpoint of the intended trajectory at ``t`` (None before a plan)."""
        return None if self.intended is None else self.intended.setpoint(t)
