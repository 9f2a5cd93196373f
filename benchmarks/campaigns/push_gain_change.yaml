# The suite's 48 pushes, adaptive only, with the gain QP's L1 gain-change term
# (gain_change_weight 1e4, on top of the defaults' quadratic gain-rate term): a gain stays
# exactly where it was unless moving it pays. Does it bring the pushes' gain reversals
# under 5 per second, and at what cost in the waist's shock and in solver time?
# docs/reproduction.md ("Gain reversals in the pushes") has the numbers, against the
# suite's own adaptive pushes:
#   fall-diagram sweep benchmarks/campaigns/push_gain_change.yaml --workers 2 --out out/push_gain_change
push_gain_change:
  methods: [adaptive]
  duration: 7.0
  run_time_limit: 600.0
  families:
  - name: gain_change
    scenario: {file: ../../scenarios/push_forward.yaml}
    set: {controller.adaptive.qp.gain_change_weight: 10000.0}
    grid:
      push_azimuth_deg: [0.0, 22.5, 45.0, 67.5, 90.0, 112.5, 135.0, 157.5, 180.0, 202.5,
                         225.0, 247.5, 270.0, 292.5, 315.0, 337.5]
      push_force: [100.0, 200.0, 300.0]
