# Two UAS cross at right angles: one flies west to east, the other south to north, over
# the same distance in the same time, so their independent plans reach the crossing point
# at the same step (a conflict by Definition 1).
name: crossing_2uas
dt: 0.1
duration: 4.0
delta: 0.1
regions:
  arena: {lo: [-2.5, -2.5, 0.0], hi: [2.5, 2.5, 2.5], kind: workspace}
  goal_east: {lo: [1.3, -0.2, 0.8], hi: [1.7, 0.2, 1.2], kind: goal}
  goal_north: {lo: [-0.2, 1.3, 0.8], hi: [0.2, 1.7, 1.2], kind: goal}
workspace: arena
uas:
  - id: 1
    initial: {position: [-1.5, 0.0, 1.0]}
    mission: {eventually: {interval: [0, 4], formula: {in: goal_east}}}
  - id: 2
    initial: {position: [0.0, -1.5, 1.0]}
    mission: {eventually: {interval: [0, 4], formula: {in: goal_north}}}
