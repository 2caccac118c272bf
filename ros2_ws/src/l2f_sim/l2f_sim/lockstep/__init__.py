"""The lockstep fleet harness: fleets of 2 to 256 UAS in process, deterministic, no ROS.

``./l2f fleet SCENARIO`` (:mod:`l2f_sim.lockstep.cli`) flies a plan file or a generated
scenario (:mod:`~l2f_sim.lockstep.generators`, plans in :mod:`~l2f_sim.lockstep.plans`)
with a deconfliction method (:mod:`~l2f_sim.lockstep.methods`, by name in
:mod:`~l2f_sim.lockstep.registry`) in 10 Hz cycles over a delayed, lossy link, vehicles
tracking the methods' setpoints at 50 Hz (:mod:`~l2f_sim.lockstep.harness`), and scores
every run (:mod:`~l2f_sim.lockstep.metrics`); campaigns of runs go through a process
pool (:mod:`~l2f_sim.lockstep.campaign`), methods side by side through
:mod:`~l2f_sim.lockstep.comparison`. ``docs/fleet.md`` describes it.
"""
