# Pushed backward towards a table behind the robot (top at 0.75 m, its near edge 0.4 m
# behind the heels' line): the arms swing back and the hands land on the table top before
# the pelvis meets its edge (the arms' reach on a surface behind the back,
# controller.reshaping.reach_surfaces "behind", docs/tasks.md "Walls").
fall_table_behind:
  duration: 3.0
  initial:
    drop_height: 0.0
    joint_positions: {R_HIP_P: -0.15, R_KNEE_P: 0.30, R_ANKLE_P: -0.15, L_HIP_P: -0.15, L_KNEE_P: 0.30, L_ANKLE_P: -0.15, R_SHOULDER_R: -0.15, L_SHOULDER_R: 0.15, R_ELBOW_P: -0.30, L_ELBOW_P: -0.30}
  environment:
    boxes:
    - {name: table, center: [-0.7, 0.0, 0.375], size: [0.6, 1.2, 0.75], landing_faces: [top],
       color: [0.55, 0.4, 0.25, 1.0]}
  pushes:
  - {body: torso, force: [-200.0, 0.0, 0.0], point: [0.0, 0.0, 0.2], start: 0.3, duration: 0.2}
  controller: {method: adaptive}
