# The 1 m drop with the paper's post-impact QP alone (section V): no stance controller after
# the absorption, so the gain profiles of Figs. 4-6 run for the whole landing.
# Run all four gain strategies:   fall-diagram compare scenarios/drop_1m_paper_qp.yaml
# One of them:                    fall-diagram run scenarios/drop_1m_paper_qp.yaml --method adaptive
# Every field and its default: docs/scenarios.md.
drop_1m_paper_qp:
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
    time_step: 0.001
    contact_model: point
    discrete_contact_approximation: lagged   # Drake SAP solver, Hunt-Crossley dissipation
  controller:
    method: stiff
    control_period: 0.005
    adaptive:
      stance: {enabled: false}   # the paper leaves what follows the absorption open
      recovery: {enabled: false}
      select_unchained_at_landing: false   # the paper's chains stop at the chest
      head_clearance_weight: 0.0           # no head dampers in the paper's QP
      stiff_motors: []                     # the paper's S: every joint of a chain
      # the paper's eqs. (10)-(15) at the control ticks only: no hold rows, no engagement
      # floor, no gain-rate term, no joint-limit damper, no torque-guard ticks between them,
      # the last gains held while no contact is left (docs/method.md)
      torque_guard: null
      airborne_qp: false
      limit_damper_weight: 0.0
      qp: {hold_torque_rows: false, engagement_floor: null, gain_rate_weight: 0.0}
  fall_detection:
    enabled: false            # section VI's drop tests the post-impact stage alone
  recording:
    enabled: true
    frames_per_second: 60
  output_dir: out
