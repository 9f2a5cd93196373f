# Gain-QP ablations over the first 50 of the fall suite's drops (same seed and draws: the
# same falls as the suite's `drops`), adaptive only. docs/reproduction.md, "Gain ablations",
# has the numbers (engagement_floor 0.0 is the floor off: K >= 0 holds anyway):
#   fall-diagram sweep benchmarks/campaigns/gain_ablations.yaml --workers 2 --out out/gain_ablations
gain_ablations:
  methods: [adaptive]
  duration: 7.0
  run_time_limit: 600.0
  families:
  # the defaults: hold rows for the measured accelerations, K >= 0.2 K_max
  - name: defaults
    scenario: {file: ../../scenarios/drop_1m.yaml, name: drop_1m}
    samples: 50
    seed: 1
    set: {}
    random:
      drop_height: {uniform: [0.3, 1.5]}
      base_tilt: {uniform: [0.0, 0.15]}
      base_tilt_azimuth_deg: {uniform: [-180.0, 180.0]}
      base_speed: {uniform: [0.0, 0.8]}
      base_velocity_azimuth_deg: {uniform: [-180.0, 180.0]}
  # the paper's rows: neither hold rows nor engagement floor
  - name: paper_rows
    scenario: {file: ../../scenarios/drop_1m.yaml, name: drop_1m}
    samples: 50
    seed: 1
    set: {controller.adaptive.qp.hold_torque_rows: false, controller.adaptive.qp.engagement_floor: 0.0}
    random:
      drop_height: {uniform: [0.3, 1.5]}
      base_tilt: {uniform: [0.0, 0.15]}
      base_tilt_azimuth_deg: {uniform: [-180.0, 180.0]}
      base_speed: {uniform: [0.0, 0.8]}
      base_velocity_azimuth_deg: {uniform: [-180.0, 180.0]}
  # hold rows, no engagement floor
  - name: no_floor
    scenario: {file: ../../scenarios/drop_1m.yaml, name: drop_1m}
    samples: 50
    seed: 1
    set: {controller.adaptive.qp.engagement_floor: 0.0}
    random:
      drop_height: {uniform: [0.3, 1.5]}
      base_tilt: {uniform: [0.0, 0.15]}
      base_tilt_azimuth_deg: {uniform: [-180.0, 180.0]}
      base_speed: {uniform: [0.0, 0.8]}
      base_velocity_azimuth_deg: {uniform: [-180.0, 180.0]}
  # engagement floor, no hold rows
  - name: no_hold
    scenario: {file: ../../scenarios/drop_1m.yaml, name: drop_1m}
    samples: 50
    seed: 1
    set: {controller.adaptive.qp.hold_torque_rows: false}
    random:
      drop_height: {uniform: [0.3, 1.5]}
      base_tilt: {uniform: [0.0, 0.15]}
      base_tilt_azimuth_deg: {uniform: [-180.0, 180.0]}
      base_speed: {uniform: [0.0, 0.8]}
      base_velocity_azimuth_deg: {uniform: [-180.0, 180.0]}
  # the floor on K / K_max + B / B_max instead of K / K_max
  - name: floor_either
    scenario: {file: ../../scenarios/drop_1m.yaml, name: drop_1m}
    samples: 50
    seed: 1
    set: {controller.adaptive.qp.engagement_mode: either}
    random:
      drop_height: {uniform: [0.3, 1.5]}
      base_tilt: {uniform: [0.0, 0.15]}
      base_tilt_azimuth_deg: {uniform: [-180.0, 180.0]}
      base_speed: {uniform: [0.0, 0.8]}
      base_velocity_azimuth_deg: {uniform: [-180.0, 180.0]}
  # the defaults and a gain-rate term of weight 1000
  - name: gain_rate
    scenario: {file: ../../scenarios/drop_1m.yaml, name: drop_1m}
    samples: 50
    seed: 1
    set: {controller.adaptive.qp.gain_rate_weight: 1000.0}
    random:
      drop_height: {uniform: [0.3, 1.5]}
      base_tilt: {uniform: [0.0, 0.15]}
      base_tilt_azimuth_deg: {uniform: [-180.0, 180.0]}
      base_speed: {uniform: [0.0, 0.8]}
      base_velocity_azimuth_deg: {uniform: [-180.0, 180.0]}
