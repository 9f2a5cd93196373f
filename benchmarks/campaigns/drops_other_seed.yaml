# 60 drops from the fall suite's drops distribution with another seed (21; the suite's is 1):
# falls outside the suite for a setting chosen on the suite's drops, stiff and adaptive on
# the same falls (docs/reproduction.md, "The gain-rate window of a feet-first landing"):
#   fall-diagram sweep benchmarks/campaigns/drops_other_seed.yaml --workers 2 --out DIR [--set K=V]
#   python benchmarks/family_outcomes.py DIR --per-fall stiff
drops_other_seed:
  methods: [stiff, adaptive]
  duration: 7.0
  run_time_limit: 600.0
  families:
  - name: drops
    scenario: {file: ../../scenarios/drop_1m.yaml, name: drop_1m}
    samples: 60
    seed: 21
    random:
      drop_height: {uniform: [0.3, 1.5]}
      base_tilt: {uniform: [0.0, 0.15]}
      base_tilt_azimuth_deg: {uniform: [-180.0, 180.0]}
      base_speed: {uniform: [0.0, 0.8]}
      base_velocity_azimuth_deg: {uniform: [-180.0, 180.0]}
