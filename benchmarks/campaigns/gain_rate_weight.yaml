# The gain QP's gain-rate weight (controller.adaptive.qp.gain_rate_weight, 1e4 when these ran; 3e7 since) over
# the fall suite's four families, adaptive only (the same falls as the suite; compare with
# the suite's own adaptive runs, docs/reproduction.md, "The gain-rate weight over the
# families"):
#   fall-diagram sweep benchmarks/campaigns/gain_rate_weight.yaml --campaign rate_1e7 --workers 2 --keep-logs --out out/rate_1e7
#   (rate_1e7_fallback: the same with the gain QP's fallback_solver clarabel)
# All with the joint-limit damper's weight of then, 1000 (the default since: 3000).
#   python benchmarks/gain_reversals.py out/rate_1e7 --families pushes,walls,tables
#   python benchmarks/compare_campaigns.py out/fall_suite out/rate_1e7 --match params --ignore controller.adaptive.qp.gain_rate_weight,controller.adaptive.limit_damper_weight --methods adaptive
rate_1e6:
  methods: [adaptive]
  duration: 7.0
  run_time_limit: 600.0
  families:
  - name: drops
    scenario: {file: ../../scenarios/drop_1m.yaml, name: drop_1m}
    set: {controller.adaptive.limit_damper_weight: 1000.0, controller.adaptive.qp.gain_rate_weight: 1.0e+6}
    samples: 100
    seed: 1
    random:
      drop_height: {uniform: [0.3, 1.5]}
      base_tilt: {uniform: [0.0, 0.15]}
      base_tilt_azimuth_deg: {uniform: [-180.0, 180.0]}
      base_speed: {uniform: [0.0, 0.8]}
      base_velocity_azimuth_deg: {uniform: [-180.0, 180.0]}
  - name: pushes
    scenario: {file: ../../scenarios/push_forward.yaml}
    set: {controller.adaptive.limit_damper_weight: 1000.0, controller.adaptive.qp.gain_rate_weight: 1.0e+6}
    grid:
      push_azimuth_deg: [0.0, 22.5, 45.0, 67.5, 90.0, 112.5, 135.0, 157.5, 180.0, 202.5,
                         225.0, 247.5, 270.0, 292.5, 315.0, 337.5]
      push_force: [100.0, 200.0, 300.0]
  - name: walls
    scenario: {file: ../../scenarios/fall_wall.yaml}
    set: {controller.adaptive.limit_damper_weight: 1000.0, controller.adaptive.qp.gain_rate_weight: 1.0e+6}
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
    set: {controller.adaptive.limit_damper_weight: 1000.0, controller.adaptive.qp.gain_rate_weight: 1.0e+6}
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
rate_1e7:
  methods: [adaptive]
  duration: 7.0
  run_time_limit: 600.0
  families:
  - name: drops
    scenario: {file: ../../scenarios/drop_1m.yaml, name: drop_1m}
    set: {controller.adaptive.limit_damper_weight: 1000.0, controller.adaptive.qp.gain_rate_weight: 1.0e+7}
    samples: 100
    seed: 1
    random:
      drop_height: {uniform: [0.3, 1.5]}
      base_tilt: {uniform: [0.0, 0.15]}
      base_tilt_azimuth_deg: {uniform: [-180.0, 180.0]}
      base_speed: {uniform: [0.0, 0.8]}
      base_velocity_azimuth_deg: {uniform: [-180.0, 180.0]}
  - name: pushes
    scenario: {file: ../../scenarios/push_forward.yaml}
    set: {controller.adaptive.limit_damper_weight: 1000.0, controller.adaptive.qp.gain_rate_weight: 1.0e+7}
    grid:
      push_azimuth_deg: [0.0, 22.5, 45.0, 67.5, 90.0, 112.5, 135.0, 157.5, 180.0, 202.5,
                         225.0, 247.5, 270.0, 292.5, 315.0, 337.5]
      push_force: [100.0, 200.0, 300.0]
  - name: walls
    scenario: {file: ../../scenarios/fall_wall.yaml}
    set: {controller.adaptive.limit_damper_weight: 1000.0, controller.adaptive.qp.gain_rate_weight: 1.0e+7}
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
    set: {controller.adaptive.limit_damper_weight: 1000.0, controller.adaptive.qp.gain_rate_weight: 1.0e+7}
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
rate_1e7_fallback:
  methods: [adaptive]
  duration: 7.0
  run_time_limit: 600.0
  families:
  - name: drops
    scenario: {file: ../../scenarios/drop_1m.yaml, name: drop_1m}
    set: {controller.adaptive.limit_damper_weight: 1000.0, controller.adaptive.qp.gain_rate_weight: 1.0e+7, controller.adaptive.qp.fallback_solver: clarabel}
    samples: 100
    seed: 1
    random:
      drop_height: {uniform: [0.3, 1.5]}
      base_tilt: {uniform: [0.0, 0.15]}
      base_tilt_azimuth_deg: {uniform: [-180.0, 180.0]}
      base_speed: {uniform: [0.0, 0.8]}
      base_velocity_azimuth_deg: {uniform: [-180.0, 180.0]}
  - name: pushes
    scenario: {file: ../../scenarios/push_forward.yaml}
    set: {controller.adaptive.limit_damper_weight: 1000.0, controller.adaptive.qp.gain_rate_weight: 1.0e+7, controller.adaptive.qp.fallback_solver: clarabel}
    grid:
      push_azimuth_deg: [0.0, 22.5, 45.0, 67.5, 90.0, 112.5, 135.0, 157.5, 180.0, 202.5,
                         225.0, 247.5, 270.0, 292.5, 315.0, 337.5]
      push_force: [100.0, 200.0, 300.0]
  - name: walls
    scenario: {file: ../../scenarios/fall_wall.yaml}
    set: {controller.adaptive.limit_damper_weight: 1000.0, controller.adaptive.qp.gain_rate_weight: 1.0e+7, controller.adaptive.qp.fallback_solver: clarabel}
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
    set: {controller.adaptive.limit_damper_weight: 1000.0, controller.adaptive.qp.gain_rate_weight: 1.0e+7, controller.adaptive.qp.fallback_solver: clarabel}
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
