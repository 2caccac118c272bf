# The paper's 4-UAS case study (Sec. "Case study", Fig. "Workspace for the case study"):
# four UAS must reach their goal boxes within 4 s while avoiding a vertical wall, with a
# pairwise separation of 0.1 m (inf-norm):
#   phi_j = F_[0,4] (p_j in goal_j)  and  G_[0,4] not (p_j in wall)
# Geometry (our reading of the figure): the UAS start in a column at x = -1.5 m, west of a
# thin wall at x = 0 (2 m wide, 1.8 m tall); their goals lie east of the wall with the
# north-south order reversed (UAS 1 starts southmost and ends northmost), so every path
# crosses every other one behind the wall and independently planned UAS conflict.
# The arena keeps the UAS inside a 5 x 4 x 2.5 m flight volume.
name: case_study_4uas
dt: 0.1
duration: 4.0
delta: 0.1
limits: {v_max: 2.0, a_max: 5.9}
regions:
  arena: {lo: [-2.5, -2.0, 0.0], hi: [2.5, 2.0, 2.5], kind: workspace}
  wall: {lo: [-0.1, -1.0, 0.0], hi: [0.1, 1.0, 1.8], kind: unsafe}
  goal_1: {lo: [1.3, 0.7, 0.8], hi: [1.7, 1.1, 1.2], kind: goal}
  goal_2: {lo: [1.3, 0.1, 0.8], hi: [1.7, 0.5, 1.2], kind: goal}
  goal_3: {lo: [1.3, -0.5, 0.8], hi: [1.7, -0.1, 1.2], kind: goal}
  goal_4: {lo: [1.3, -1.1, 0.8], hi: [1.7, -0.7, 1.2], kind: goal}
obstacles: [wall]
workspace: arena
uas:
  - id: 1
    initial: {position: [-1.5, -0.9, 1.0]}
    mission: {eventually: {interval: [0, 4], formula: {in: goal_1}}}
  - id: 2
    initial: {position: [-1.5, -0.3, 1.0]}
    mission: {eventually: {interval: [0, 4], formula: {in: goal_2}}}
  - id: 3
    initial: {position: [-1.5, 0.3, 1.0]}
    mission: {eventually: {interval: [0, 4], formula: {in: goal_3}}}
  - id: 4
    initial: {position: [-1.5, 0.9, 1.0]}
    mission: {eventually: {interval: [0, 4], formula: {in: goal_4}}}
