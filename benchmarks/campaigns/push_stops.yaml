# The suite's 48 pushes (16 directions x 100/200/300 N), stiff and adaptive, with their logs,
# for benchmarks/stop_phases.py (when the stop arrivals happen: before the landing, in its
# first 0.3 s, later). docs/reproduction.md ("Where the pushes' stop arrivals come from"):
#   fall-diagram sweep benchmarks/campaigns/push_stops.yaml --workers 2 --keep-logs --out out/push_stops
#   python benchmarks/stop_phases.py out/push_stops --joint CHEST_P
# Variants of adaptive on the same pushes: add --methods adaptive --set KEY=VALUE.
push_stops:
  methods: [stiff, adaptive]
  duration: 7.0
  run_time_limit: 600.0
  families:
  - name: pushes
    scenario: {file: ../../scenarios/push_forward.yaml}
    grid:
      push_azimuth_deg: [0.0, 22.5, 45.0, 67.5, 90.0, 112.5, 135.0, 157.5, 180.0, 202.5,
                         225.0, 247.5, 270.0, 292.5, 315.0, 337.5]
      push_force: [100.0, 200.0, 300.0]
