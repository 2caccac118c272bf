# The paper's Example 1 (two-UAS timed reach-avoid, Fig. "robustness tubes"):
#   phi_j = F_[0,6] (p_j in goal) and G_[0,6] not (p_j in unsafe),  j = 1, 2,
# plus G_[0,6] |p_1 - p_2|_inf >= delta when planned centrally. Both UAS share one goal;
# the unsafe box (a no-fly zone) sits between their starts and the goal.
name: reach_avoid_2uas
dt: 0.1
duration: 6.0
delta: 0.1
regions:
  arena: {lo: [-2.0, -2.0, 0.0], hi: [2.0, 2.0, 2.5], kind: workspace}
  unsafe: {lo: [-0.4, -0.4, 0.0], hi: [0.4, 0.4, 2.5], kind: unsafe}
  goal: {lo: [1.0, -0.5, 0.5], hi: [1.6, 0.5, 1.5], kind: goal}
workspace: arena
uas:
  - id: 1
    initial: {position: [-1.4, -0.3, 1.0]}
    mission:
      and:
        - eventually: {interval: [0, 6], formula: {in: goal}}
        - always: {interval: [0, 6], formula: {not: {in: unsafe}}}
  - id: 2
    initial: {position: [-1.4, 0.3, 1.0]}
    mission:
      and:
        - eventually: {interval: [0, 6], formula: {in: goal}}
        - always: {interval: [0, 6], formula: {not: {in: unsafe}}}
