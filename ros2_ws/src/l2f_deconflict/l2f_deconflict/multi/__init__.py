"""The multi-UAS decentralised method: one CA-MPC per UAS per cycle against all neighbours.

Each UAS, every cycle, commits a look-ahead that ends at rest and that it has checked
against every committed look-ahead it holds (fixed obstacles: one separation face per
neighbour per step in its CA-MPC, proposed pairwise by the policy and repaired where
the LP misses). What it committed before stays clear of them, so it always has a
trajectory it can fly: the next one, or braking to rest on the one committed. No
proposals are exchanged, only look-aheads. See ``docs/multi.md``. Nothing here imports
ROS.

Files: :mod:`.config` (settings), :mod:`.priority` (the order), :mod:`.screening`
(neighbours in reach), :mod:`.faces` (faces per pair, repairs, restarts), :mod:`.lanes`
(lanes by heading inside the tube), :mod:`.lane_change` (the other lanes of the tube,
tried before an LP), :mod:`.check` (the check before adoption),
:mod:`.fallback` (brake to hover, stopped look-aheads), :mod:`.planner` (the LP of a
cycle), :mod:`.agent` (the per-UAS cycle).
"""

from l2f_deconflict.multi.agent import MultiAgent, make_multi_agents
from l2f_deconflict.multi.check import Obstacles, clear, clearance, conflicts
from l2f_deconflict.multi.config import MultiConfig
from l2f_deconflict.multi.faces import RESTARTS, restart_windows
from l2f_deconflict.multi.fallback import brake_inputs, brake_to_hover, stop_tail
from l2f_deconflict.multi.lane_change import change_lane, lane_lattice, lane_windows, nearest_first
from l2f_deconflict.multi.lanes import lane_levels, lane_offset, lane_ramp, laned
from l2f_deconflict.multi.planner import CyclePlanner, PlanResult, PlanStatus
from l2f_deconflict.multi.priority import id_hash, outranks, rank
from l2f_deconflict.multi.screening import in_reach, in_reach_loop, nearest, window_gaps

__all__ = [
    "RESTARTS",
    "CyclePlanner",
    "MultiAgent",
    "MultiConfig",
    "Obstacles",
    "PlanResult",
    "PlanStatus",
    "brake_inputs",
    "brake_to_hover",
    "change_lane",
    "clear",
    "clearance",
    "conflicts",
    "id_hash",
    "in_reach",
    "in_reach_loop",
    "lane_lattice",
    "lane_levels",
    "lane_offset",
    "lane_ramp",
    "lane_windows",
    "laned",
    "make_multi_agents",
    "nearest",
    "nearest_first",
    "outranks",
    "rank",
    "restart_windows",
    "stop_tail",
    "window_gaps",
]
