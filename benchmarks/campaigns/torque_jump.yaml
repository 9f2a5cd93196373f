# The suite's push, wall and table families, adaptive only, for the gain QP's torque-jump
# term (controller.adaptive.qp.torque_jump_weight; docs/reproduction.md, "A weight on the
# torque's jump"): the defaults, then the term on top of them:
#   fall-diagram sweep benchmarks/campaigns/torque_jump.yaml --workers 2 --out out/tj_0
#   fall-diagram sweep benchmarks/campaigns/torque_jump.yaml --workers 2 --out out/tj_1e5 \
#       --set controller.adaptive.qp.torque_jump_weight=1.0e+5
#   python benchmarks/family_outcomes.py out/tj_0 out/tj_1e5
# (--limit 48: the pushes alone.)
torque_jump:
  methods: [adaptive]
  duration: 7.0
  run_time_limit: 600.0
  families:
  - name: pushes
    scenario: {file: ../../scenarios/push_forward.yaml}
    grid:
      push_azimuth_deg: [0.0, 22.5, 45.0, 67.5, 90.0, 112.5, 135.0, 157.5, 180.0, 202.5,
                         225.0, 247.5, 270.0, 292.5, 315.0, 337.5]
      push_force: [100.0, 200.0, 300.0]
  - name: walls
    scenario: {file: ../../scenarios/fall_wall.yaml}
    obstacle: {size: [0.1, 3.0, 2.0], landing_faces: [back], color: [0.7, 0.7, 0.75, 1.0]}
    samples: 30
    seed: 2
    random:
      push_azimuth_deg: {uniform: [-180.0, 180.0]}
      push_force: {uniform: [150.0, 300.0]}
      obstacle_distance: {uniform: [0.5, 1.0]}
      obstacle_bearing_deg: {uniform: [-30.0, 30.0]}
  - name: tables
    scenario: {file: ../../scenarios/fall_table.yaml}
    obstacle: {name: table, size: [0.6, 1.2, 0.75], landing_faces: [top],
               color: [0.55, 0.4, 0.25, 1.0]}
    samples: 30
    seed: 3
    random:
      push_azimuth_deg: {uniform: [-180.0, 180.0]}
      push_force: {uniform: [150.0, 300.0]}
      obstacle_distance: {uniform: [0.3, 0.8]}
      obstacle_bearing_deg: {uniform: [-30.0, 30.0]}
      obstacle_height: {uniform: [0.6, 0.9]}
