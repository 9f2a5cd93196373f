# The suite's outcomes against the QP solver and the plant step, on a slice of the fall
# suite: its first 20 drops (same seed and draws) and its 200 N pushes in 4 directions,
# every method. Each campaign sets one more parameter; compare each with the fall suite's
# own runs of the same falls (docs/reproduction.md, "Solver and plant step"):
#   fall-diagram sweep benchmarks/campaigns/solver_step_slice.yaml --campaign solver_clarabel --workers 2 --out out/slice_clarabel
#   fall-diagram sweep benchmarks/campaigns/solver_step_slice.yaml --campaign plant_step_05ms --workers 2 --out out/slice_step
#   python benchmarks/compare_campaigns.py out/fall_suite out/slice_clarabel --match params --ignore solver
#   python benchmarks/compare_campaigns.py out/fall_suite out/slice_step --match params --ignore time_step
# Without a fall suite run at the same code, the slice itself at the defaults (DAQP, 1 ms)
# is the reference:
#   fall-diagram sweep benchmarks/campaigns/solver_step_slice.yaml --campaign baseline --workers 2 --out out/slice_base
#   python benchmarks/compare_campaigns.py out/slice_base out/slice_clarabel --match params --ignore solver
baseline:
  methods: [stiff, oneshot, zero, adaptive]
  duration: 7.0
  run_time_limit: 900.0
  families:
  - name: drops
    scenario: {file: ../../scenarios/drop_1m.yaml, name: drop_1m}
    samples: 20
    seed: 1
    random:
      drop_height: {uniform: [0.3, 1.5]}
      base_tilt: {uniform: [0.0, 0.15]}
      base_tilt_azimuth_deg: {uniform: [-180.0, 180.0]}
      base_speed: {uniform: [0.0, 0.8]}
      base_velocity_azimuth_deg: {uniform: [-180.0, 180.0]}
  - name: pushes
    scenario: {file: ../../scenarios/push_forward.yaml}
    grid:
      push_azimuth_deg: [0.0, 90.0, 180.0, 270.0]
      push_force: [200.0]
solver_clarabel:
  methods: [stiff, oneshot, zero, adaptive]
  duration: 7.0
  run_time_limit: 900.0
  families:
  - name: drops
    scenario: {file: ../../scenarios/drop_1m.yaml, name: drop_1m}
    samples: 20
    seed: 1
    set: {solver: clarabel}
    random:
      drop_height: {uniform: [0.3, 1.5]}
      base_tilt: {uniform: [0.0, 0.15]}
      base_tilt_azimuth_deg: {uniform: [-180.0, 180.0]}
      base_speed: {uniform: [0.0, 0.8]}
      base_velocity_azimuth_deg: {uniform: [-180.0, 180.0]}
  - name: pushes
    scenario: {file: ../../scenarios/push_forward.yaml}
    set: {solver: clarabel}
    grid:
      push_azimuth_deg: [0.0, 90.0, 180.0, 270.0]
      push_force: [200.0]
plant_step_05ms:
  methods: [stiff, oneshot, zero, adaptive]
  duration: 7.0
  run_time_limit: 900.0
  families:
  - name: drops
    scenario: {file: ../../scenarios/drop_1m.yaml, name: drop_1m}
    samples: 20
    seed: 1
    set: {time_step: 0.0005}
    random:
      drop_height: {uniform: [0.3, 1.5]}
      base_tilt: {uniform: [0.0, 0.15]}
      base_tilt_azimuth_deg: {uniform: [-180.0, 180.0]}
      base_speed: {uniform: [0.0, 0.8]}
      base_velocity_azimuth_deg: {uniform: [-180.0, 180.0]}
  - name: pushes
    scenario: {file: ../../scenarios/push_forward.yaml}
    set: {time_step: 0.0005}
    grid:
      push_azimuth_deg: [0.0, 90.0, 180.0, 270.0]
      push_force: [200.0]
