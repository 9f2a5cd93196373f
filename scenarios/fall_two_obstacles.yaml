# Pushed forward towards two boxes of different heights side by side (0.3 m and 0.6 m):
# the landing search prefers the higher surface it can reach (IV-B).
fall_two_obstacles:
  duration: 2.5
  initial:
    drop_height: 0.0
    joint_positions: {R_HIP_P: -0.15, R_KNEE_P: 0.30, R_ANKLE_P: -0.15, L_HIP_P: -0.15, L_KNEE_P: 0.30, L_ANKLE_P: -0.15, R_SHOULDER_R: -0.15, L_SHOULDER_R: 0.15, R_ELBOW_P: -0.30, L_ELBOW_P: -0.30}
  environment:
    boxes:
    - {name: low_box, center: [0.9, 0.35, 0.15], size: [0.5, 0.6, 0.3], landing_faces: [top],
       color: [0.45, 0.55, 0.35, 1.0]}
    - {name: high_box, center: [0.9, -0.35, 0.3], size: [0.5, 0.6, 0.6], landing_faces: [top],
       color: [0.35, 0.45, 0.6, 1.0]}
  pushes:
  - {body: torso, force: [250.0, 0.0, 0.0], point: [0.0, 0.0, 0.2], start: 0.3, duration: 0.2}
  controller: {method: adaptive}
