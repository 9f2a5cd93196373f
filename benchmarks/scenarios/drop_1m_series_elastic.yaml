# The 1 m drop with series-elastic drives (docs/impact_physics.md, "The drives"): the
# rotors behind their gears' torsional springs; the step resolves the gears' highest mode.
#   fall-diagram run benchmarks/scenarios/drop_1m_series_elastic.yaml --method adaptive --no-recording
drop_1m_series_elastic:
  duration: 5.0
  initial:
    drop_height: 1.0          # lowest sole point 1 m above the floor, released at rest
    joint_positions:          # knees slightly bent, feet parallel to the floor
      R_HIP_P: -0.15
      R_KNEE_P: 0.30
      R_ANKLE_P: -0.15
      L_HIP_P: -0.15
      L_KNEE_P: 0.30
      L_ANKLE_P: -0.15
      R_SHOULDER_R: -0.15
      L_SHOULDER_R: 0.15
      R_ELBOW_P: -0.30
      L_ELBOW_P: -0.30
  plant:
    time_step: 0.0001
    contact_model: point
    discrete_contact_approximation: lagged   # Drake SAP solver, Hunt-Crossley dissipation
  controller:
    method: stiff
    control_period: 0.005
  fall_detection:
    enabled: false            # section VI's drop tests the post-impact stage alone
  recording:
    enabled: true
    frames_per_second: 60
  output_dir: out
  actuators:
    model: series_elastic
