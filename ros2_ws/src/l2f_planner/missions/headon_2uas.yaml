# Two UAS swap ends of a 3 m corridor within 4 s: their independent plans are mirror
# images and meet head-on at the middle at the same time (a conflict by Definition 1).
name: headon_2uas
dt: 0.1
duration: 4.0
delta: 0.1
regions:
  arena: {lo: [-2.5, -1.5, 0.0], hi: [2.5, 1.5, 2.5], kind: workspace}
  goal_east: {lo: [1.3, -0.2, 0.8], hi: [1.7, 0.2, 1.2], kind: goal}
  goal_west: {lo: [-1.7, -0.2, 0.8], hi: [-1.3, 0.2, 1.2], kind: goal}
workspace: arena
uas:
  - id: 1
    initial: {position: [-1.5, 0.0, 1.0]}
    mission: {eventually: {interval: [0, 4], formula: {in: goal_east}}}
  - id: 2
    initial: {position: [1.5, 0.0, 1.0]}
    mission: {eventually: {interval: [0, 4], formula: {in: goal_west}}}
