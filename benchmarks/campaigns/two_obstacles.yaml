# The two-obstacle fall (scenarios/fall_two_obstacles.yaml: two boxes, 0.3 and 0.6 m high,
# side by side 0.9 m ahead) as a family: the push's direction and magnitude drawn around
# the scenario's 250 N forward push, adaptive only, run 2.5 s as the scenario. `defaults`:
# the adaptive defaults; `rate_3e7`: the gain-rate weight 3e7 candidate (the Clarabel
# fallback, the joint-limit damper at 3000; docs/reproduction.md, "A weight on B,
# heavier weights, and the whole suite at 3e7"):
#   fall-diagram sweep benchmarks/campaigns/two_obstacles.yaml --campaign defaults --workers 2 --out out/two_obst
#   fall-diagram sweep benchmarks/campaigns/two_obstacles.yaml --campaign rate_3e7 --workers 2 --out out/two_obst_3e7
#   python benchmarks/compare_campaigns.py out/two_obst out/two_obst_3e7 --match params --ignore controller.adaptive.qp.gain_rate_weight,controller.adaptive.qp.fallback_solver,controller.adaptive.limit_damper_weight
defaults:
  methods: [adaptive]
  families:
  - name: two_obstacles
    scenario: {file: ../../scenarios/fall_two_obstacles.yaml}
    samples: 20
    seed: 4
    random:
      push_azimuth_deg: {uniform: [-20.0, 20.0]}
      push_force: {uniform: [200.0, 300.0]}
rate_3e7:
  methods: [adaptive]
  families:
  - name: two_obstacles
    scenario: {file: ../../scenarios/fall_two_obstacles.yaml}
    set: {controller.adaptive.qp.gain_rate_weight: 3.0e+7, controller.adaptive.qp.fallback_solver: clarabel, controller.adaptive.limit_damper_weight: 3000.0}
    samples: 20
    seed: 4
    random:
      push_azimuth_deg: {uniform: [-20.0, 20.0]}
      push_force: {uniform: [200.0, 300.0]}
