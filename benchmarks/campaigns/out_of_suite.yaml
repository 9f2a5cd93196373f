# Falls outside the fall suite's ranges and seeds, every method on the same falls: a check
# that the suite's claims are not tuned to its points (docs/reproduction.md, "Falls outside
# the suite"):
#   fall-diagram sweep benchmarks/campaigns/out_of_suite.yaml --workers 2 --out out/out_of_suite
#   python benchmarks/family_outcomes.py out/out_of_suite
# Drops from 0.2-1.7 m (suite: 0.3-1.5), tilt up to 0.2 rad (0.15), speed up to 1 m/s
# (0.8), on floors of friction 0.3-1.2 (the scenario's 1.0); pushes in any direction (not
# the suite's 16), 60-380 N (100-300) for 0.1-0.3 s (0.2) at 0-0.35 m on the torso (0.2),
# on the same floors; walls 0.4-1.2 m away (0.5-1.0) on a bearing within 45 degrees (30);
# tables 0.25-0.9 m away (0.3-0.8), 0.5-1.0 m high (0.6-0.9), straight ahead of the push.
out_of_suite:
  methods: [stiff, oneshot, zero, adaptive]
  duration: 7.0
  run_time_limit: 600.0
  families:
  - name: drops_oos
    scenario: {file: ../../scenarios/drop_1m.yaml, name: drop_1m}
    samples: 30
    seed: 101
    random:
      drop_height: {uniform: [0.2, 1.7]}
      base_tilt: {uniform: [0.0, 0.2]}
      base_tilt_azimuth_deg: {uniform: [-180.0, 180.0]}
      base_speed: {uniform: [0.0, 1.0]}
      base_velocity_azimuth_deg: {uniform: [-180.0, 180.0]}
      floor_friction: {uniform: [0.3, 1.2]}
  - name: pushes_oos
    scenario: {file: ../../scenarios/push_forward.yaml}
    samples: 40
    seed: 102
    random:
      push_azimuth_deg: {uniform: [-180.0, 180.0]}
      push_force: {uniform: [60.0, 380.0]}
      push_height: {uniform: [0.0, 0.35]}
      push_duration: {uniform: [0.1, 0.3]}
      floor_friction: {uniform: [0.3, 1.2]}
  - name: walls_oos
    scenario: {file: ../../scenarios/fall_wall.yaml}
    obstacle: {size: [0.1, 3.0, 2.0], landing_faces: [back], color: [0.7, 0.7, 0.75, 1.0]}
    samples: 20
    seed: 103
    random:
      push_azimuth_deg: {uniform: [-180.0, 180.0]}
      push_force: {uniform: [150.0, 300.0]}
      obstacle_distance: {uniform: [0.4, 1.2]}
      obstacle_bearing_deg: {uniform: [-45.0, 45.0]}
  - name: tables_oos
    scenario: {file: ../../scenarios/fall_table.yaml}
    obstacle: {name: table, size: [0.6, 1.2, 0.75], landing_faces: [top], color: [0.55, 0.4, 0.25, 1.0]}
    samples: 20
    seed: 104
    random:
      push_azimuth_deg: {uniform: [-180.0, 180.0]}
      push_force: {uniform: [150.0, 300.0]}
      obstacle_distance: {uniform: [0.25, 0.9]}
      obstacle_height: {uniform: [0.5, 1.0]}
# Its walls alone, adaptive, for the lean option (docs/reproduction.md, "Falls outside the
# suite"; the same falls as above):
#   fall-diagram sweep benchmarks/campaigns/out_of_suite.yaml --campaign walls --workers 2 \
#       --set controller.adaptive.stance.lean=true --out out/oos_walls_lean
walls:
  methods: [adaptive]
  duration: 7.0
  run_time_limit: 600.0
  families:
  - name: walls_oos
    scenario: {file: ../../scenarios/fall_wall.yaml}
    obstacle: {size: [0.1, 3.0, 2.0], landing_faces: [back], color: [0.7, 0.7, 0.75, 1.0]}
    samples: 20
    seed: 103
    random:
      push_azimuth_deg: {uniform: [-180.0, 180.0]}
      push_force: {uniform: [150.0, 300.0]}
      obstacle_distance: {uniform: [0.4, 1.2]}
      obstacle_bearing_deg: {uniform: [-45.0, 45.0]}
