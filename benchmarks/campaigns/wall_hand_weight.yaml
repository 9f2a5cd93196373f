# The suite's 30 wall falls (same seed and draws), adaptive only, with the pre-impact
# hand-position task's weight raised from 30 to 100: do hands that reach their BIPs on the
# wall (at shoulder height) keep the head off it? docs/reproduction.md ("Wall falls") has
# the numbers against the suite's own adaptive runs:
#   fall-diagram sweep benchmarks/campaigns/wall_hand_weight.yaml --workers 2 --out out/wall_hand_weight
wall_hand_weight:
  methods: [adaptive]
  duration: 7.0
  run_time_limit: 600.0
  families:
  - name: walls
    scenario: {file: ../../scenarios/fall_wall.yaml}
    obstacle: {size: [0.1, 3.0, 2.0], landing_faces: [back], color: [0.7, 0.7, 0.75, 1.0]}
    set: {controller.reshaping.hand_position_weight: 100.0}
    samples: 30
    seed: 2
    random:
      push_azimuth_deg: {uniform: [-180.0, 180.0]}
      push_force: {uniform: [150.0, 300.0]}
      obstacle_distance: {uniform: [0.5, 1.0]}
      obstacle_bearing_deg: {uniform: [-30.0, 30.0]}
