# The gain-rate term's weight on B (controller.adaptive.qp.damping_rate_weight; null: the
# gain_rate_weight) with gain_rate_weight 1e7 and the gain QP's Clarabel fallback, over the
# suite's pushes, walls and tables (adaptive only; the same falls as the suite):
#   fall-diagram sweep benchmarks/campaigns/damping_rate_weight.yaml --campaign b_1e8 --workers 2 --keep-logs --out out/b_1e8
#   python benchmarks/gain_reversals.py out/b_1e8 --families pushes,walls,tables
#   python benchmarks/family_outcomes.py out/fall_suite out/b_1e8 --methods adaptive
# b_3e7, b_1e8: gain_rate_weight 1e7 and that weight on B; kb_3e7: 3e7 on both; kb_2e7:
# 2e7 on both, the pushes only. All with the joint-limit damper's earlier weight, 1000
# (the defaults since: 3e7 on both, the damper at 3000: the fall suite). fall_3e7: the
# defaults' gain-rate weight (1e4) and gain_fall_weight 3e7 (a gain's falls cost, its
# rises do not), the defaults' damper.
# docs/reproduction.md, "The gain-rate weight over the families".
b_3e7:
  methods: [adaptive]
  duration: 7.0
  run_time_limit: 600.0
  families:
  - name: pushes
    scenario: {file: ../../scenarios/push_forward.yaml}
    set: {controller.adaptive.limit_damper_weight: 1000.0, controller.adaptive.qp.gain_rate_weight: 1.0e+7, controller.adaptive.qp.fallback_solver: clarabel, controller.adaptive.qp.damping_rate_weight: 3.0e+7}
    grid:
      push_azimuth_deg: [0.0, 22.5, 45.0, 67.5, 90.0, 112.5, 135.0, 157.5, 180.0, 202.5,
                         225.0, 247.5, 270.0, 292.5, 315.0, 337.5]
      push_force: [100.0, 200.0, 300.0]
  - name: walls
    scenario: {file: ../../scenarios/fall_wall.yaml}
    set: {controller.adaptive.limit_damper_weight: 1000.0, controller.adaptive.qp.gain_rate_weight: 1.0e+7, controller.adaptive.qp.fallback_solver: clarabel, controller.adaptive.qp.damping_rate_weight: 3.0e+7}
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
    set: {controller.adaptive.limit_damper_weight: 1000.0, controller.adaptive.qp.gain_rate_weight: 1.0e+7, controller.adaptive.qp.fallback_solver: clarabel, controller.adaptive.qp.damping_rate_weight: 3.0e+7}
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
b_1e8:
  methods: [adaptive]
  duration: 7.0
  run_time_limit: 600.0
  families:
  - name: pushes
    scenario: {file: ../../scenarios/push_forward.yaml}
    set: {controller.adaptive.limit_damper_weight: 1000.0, controller.adaptive.qp.gain_rate_weight: 1.0e+7, controller.adaptive.qp.fallback_solver: clarabel, controller.adaptive.qp.damping_rate_weight: 1.0e+8}
    grid:
      push_azimuth_deg: [0.0, 22.5, 45.0, 67.5, 90.0, 112.5, 135.0, 157.5, 180.0, 202.5,
                         225.0, 247.5, 270.0, 292.5, 315.0, 337.5]
      push_force: [100.0, 200.0, 300.0]
  - name: walls
    scenario: {file: ../../scenarios/fall_wall.yaml}
    set: {controller.adaptive.limit_damper_weight: 1000.0, controller.adaptive.qp.gain_rate_weight: 1.0e+7, controller.adaptive.qp.fallback_solver: clarabel, controller.adaptive.qp.damping_rate_weight: 1.0e+8}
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
    set: {controller.adaptive.limit_damper_weight: 1000.0, controller.adaptive.qp.gain_rate_weight: 1.0e+7, controller.adaptive.qp.fallback_solver: clarabel, controller.adaptive.qp.damping_rate_weight: 1.0e+8}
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
kb_3e7:
  methods: [adaptive]
  duration: 7.0
  run_time_limit: 600.0
  families:
  - name: pushes
    scenario: {file: ../../scenarios/push_forward.yaml}
    set: {controller.adaptive.limit_damper_weight: 1000.0, controller.adaptive.qp.gain_rate_weight: 3.0e+7, controller.adaptive.qp.fallback_solver: clarabel, controller.adaptive.qp.damping_rate_weight: 3.0e+7}
    grid:
      push_azimuth_deg: [0.0, 22.5, 45.0, 67.5, 90.0, 112.5, 135.0, 157.5, 180.0, 202.5,
                         225.0, 247.5, 270.0, 292.5, 315.0, 337.5]
      push_force: [100.0, 200.0, 300.0]
  - name: walls
    scenario: {file: ../../scenarios/fall_wall.yaml}
    set: {controller.adaptive.limit_damper_weight: 1000.0, controller.adaptive.qp.gain_rate_weight: 3.0e+7, controller.adaptive.qp.fallback_solver: clarabel, controller.adaptive.qp.damping_rate_weight: 3.0e+7}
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
    set: {controller.adaptive.limit_damper_weight: 1000.0, controller.adaptive.qp.gain_rate_weight: 3.0e+7, controller.adaptive.qp.fallback_solver: clarabel, controller.adaptive.qp.damping_rate_weight: 3.0e+7}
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
kb_2e7:
  methods: [adaptive]
  duration: 7.0
  run_time_limit: 600.0
  families:
  - name: pushes
    scenario: {file: ../../scenarios/push_forward.yaml}
    set: {controller.adaptive.limit_damper_weight: 1000.0, controller.adaptive.qp.gain_rate_weight: 2.0e+7, controller.adaptive.qp.fallback_solver: clarabel}
    grid:
      push_azimuth_deg: [0.0, 22.5, 45.0, 67.5, 90.0, 112.5, 135.0, 157.5, 180.0, 202.5,
                         225.0, 247.5, 270.0, 292.5, 315.0, 337.5]
      push_force: [100.0, 200.0, 300.0]
fall_3e7:
  methods: [adaptive]
  duration: 7.0
  run_time_limit: 600.0
  families:
  - name: pushes
    scenario: {file: ../../scenarios/push_forward.yaml}
    set: {controller.adaptive.qp.gain_fall_weight: 3.0e+7, controller.adaptive.qp.fallback_solver: clarabel}
    grid:
      push_azimuth_deg: [0.0, 22.5, 45.0, 67.5, 90.0, 112.5, 135.0, 157.5, 180.0, 202.5,
                         225.0, 247.5, 270.0, 292.5, 315.0, 337.5]
      push_force: [100.0, 200.0, 300.0]
  - name: walls
    scenario: {file: ../../scenarios/fall_wall.yaml}
    set: {controller.adaptive.qp.gain_fall_weight: 3.0e+7, controller.adaptive.qp.fallback_solver: clarabel}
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
    set: {controller.adaptive.qp.gain_fall_weight: 3.0e+7, controller.adaptive.qp.fallback_solver: clarabel}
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
