# The first 12 feet-first drops of a seed-1 draw from the fall suite's drops distribution, stiff
# and adaptive: the drop check of docs/reproduction.md ("The landing posture and the trunk
# after the landing"):
#   fall-diagram sweep benchmarks/campaigns/drops12.yaml --workers 2 --out DIR [--set K=V]
drops12:
  methods: [stiff, adaptive]
  duration: 7.0
  run_time_limit: 600.0
  families:
  - name: drops
    scenario: {file: ../../scenarios/drop_1m.yaml, name: drop_1m}
    samples: 12
    seed: 1
    random:
      drop_height: {uniform: [0.3, 1.5]}
      base_tilt: {uniform: [0.0, 0.15]}
      base_tilt_azimuth_deg: {uniform: [-180.0, 180.0]}
      base_speed: {uniform: [0.0, 0.8]}
      base_velocity_azimuth_deg: {uniform: [-180.0, 180.0]}
