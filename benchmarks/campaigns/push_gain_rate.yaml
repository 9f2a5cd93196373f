# The suite's 48 pushes, adaptive only, with the gain QP's gain-rate term (weight 1000) on
# top of the defaults: does the term that removes the gain reversals in the drops ("Gain
# ablations") keep the push outcomes? docs/reproduction.md ("Push falls") has the numbers:
#   fall-diagram sweep benchmarks/campaigns/push_gain_rate.yaml --workers 2 --out out/push_gain_rate
push_gain_rate:
  methods: [adaptive]
  duration: 7.0
  run_time_limit: 600.0
  families:
  - name: gain_rate
    scenario: {file: ../../scenarios/push_forward.yaml}
    set: {controller.adaptive.qp.gain_rate_weight: 1000.0}
    grid:
      push_azimuth_deg: [0.0, 22.5, 45.0, 67.5, 90.0, 112.5, 135.0, 157.5, 180.0, 202.5,
                         225.0, 247.5, 270.0, 292.5, 315.0, 337.5]
      push_force: [100.0, 200.0, 300.0]
