# Wall falls outside the suite (another seed, walls up to 1.2 m away), adaptive, for the
# lean after a wall landing (docs/method.md, "Phases"); with and without it:
#   fall-diagram sweep benchmarks/campaigns/wall_falls_other_seed.yaml --workers 2 --out out/walls_17
#   fall-diagram sweep benchmarks/campaigns/wall_falls_other_seed.yaml --workers 2 \
#       --set controller.adaptive.stance.lean=false --out out/walls_17_no_lean
other_seed:
  methods: [adaptive]
  duration: 7.0
  run_time_limit: 600.0
  families:
  - name: walls_17
    scenario: {file: ../../scenarios/fall_wall.yaml}
    obstacle: {size: [0.1, 3.0, 2.0], landing_faces: [back], color: [0.7, 0.7, 0.75, 1.0]}
    samples: 40
    seed: 17
    random:
      push_azimuth_deg: {uniform: [-180.0, 180.0]}
      push_force: {uniform: [150.0, 300.0]}
      obstacle_distance: {uniform: [0.5, 1.2]}
      obstacle_bearing_deg: {uniform: [-30.0, 30.0]}
