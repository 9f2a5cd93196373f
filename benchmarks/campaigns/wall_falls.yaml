# The suite's 30 wall falls (same seed and draws as scenarios/campaigns/fall_suite.yaml),
# stiff and adaptive, for ablations of the obstacle falls without the whole suite:
#   fall-diagram sweep benchmarks/campaigns/wall_falls.yaml --workers 2 --out out/wall_falls
#   fall-diagram sweep benchmarks/campaigns/wall_falls.yaml --workers 2 --methods adaptive \
#       --set controller.adaptive.contact_normals=surface --out out/wall_falls_normals
# docs/reproduction.md ("Contact normals on walls") has the numbers.
wall_falls:
  methods: [stiff, adaptive]
  duration: 7.0
  run_time_limit: 600.0
  families:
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
