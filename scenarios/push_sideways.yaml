# HRP-4 standing, pushed to its left: a side fall, which the reshaping turns towards a
# front or back fall.
push_sideways:
  duration: 2.5
  initial:
    drop_height: 0.0
    joint_positions: {R_HIP_P: -0.15, R_KNEE_P: 0.30, R_ANKLE_P: -0.15, L_HIP_P: -0.15, L_KNEE_P: 0.30, L_ANKLE_P: -0.15, R_SHOULDER_R: -0.15, L_SHOULDER_R: 0.15, R_ELBOW_P: -0.30, L_ELBOW_P: -0.30}
  pushes:
  - {body: torso, force: [0.0, 300.0, 0.0], point: [0.0, 0.0, 0.2], start: 0.3, duration: 0.2}
  controller: {method: adaptive}
