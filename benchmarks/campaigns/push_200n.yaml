# The suite's 16 pushes at 200 N (one force of benchmarks/campaigns/push_stops.yaml), stiff and
# adaptive, with their logs: the screening slice of docs/reproduction.md ("The landing posture
# and the trunk after the landing"):
#   fall-diagram sweep benchmarks/campaigns/push_200n.yaml --workers 2 --keep-logs --out DIR [--set K=V]
#   python benchmarks/stop_phases.py DIR
push_200n:
  methods: [stiff, adaptive]
  duration: 7.0
  run_time_limit: 600.0
  families:
  - name: pushes
    scenario: {file: ../../scenarios/push_forward.yaml}
    grid:
      push_azimuth_deg: [0.0, 22.5, 45.0, 67.5, 90.0, 112.5, 135.0, 157.5, 180.0, 202.5,
                         225.0, 247.5, 270.0, 292.5, 315.0, 337.5]
      push_force: [200.0]
