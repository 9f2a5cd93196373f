# The two-obstacle fall (scenarios/fall_two_obstacles.yaml: two boxes, 0.3 and 0.6 m high,
# side by side 0.9 m ahead) as a family: the push's direction and magnitude drawn around
# the scenario's 250 N forward push, adaptive only, each run to rest (7 s at most). `defaults`:
# the adaptive defaults; `rate_3e7`: the gain-rate weight 3e7 candidate (the Clarabel
# fallback, the joint-limit damper at 3000; docs/reproduction.md, "A weight on B,
# heavier weights, and the whole suite at 3e7"):
#   fall-diagram sweep benchmarks/campaigns/two_obstacles.yaml --campaign defaults --workers 2 --out out/two_obst
#   fall-diagram sweep benchmarks/campaigns/two_obstacles.yaml --campaign rate_3e7 --workers 2 --out out/two_obst_3e7
#   python benchmarks/compare_campaigns.py out/two_obst out/two_obst_3e7 --match params --ignore controller.adaptive.qp.gain_rate_weight,controller.adaptive.qp.fallback_solver,controller.adaptive.limit_damper_weight
# `single_falls`: the scenario's own push (250 N forward; 242.5 and 257.5 N for two
# settings) at the gain-rate and gain-fall weights of docs/reproduction.md's table, one
# family per setting, all with the Clarabel fallback:
#   fall-diagram sweep benchmarks/campaigns/two_obstacles.yaml --campaign single_falls --workers 2 --out out/two_obst_single
#   python benchmarks/family_outcomes.py out/two_obst_single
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
single_falls:
  methods: [adaptive]
  families:
  - name: defaults
    scenario: {file: ../../scenarios/fall_two_obstacles.yaml}
    set: {controller.adaptive.qp.fallback_solver: clarabel}
    grid:
      push_force: [242.5, 250.0, 257.5]
  - name: fall_3e7
    scenario: {file: ../../scenarios/fall_two_obstacles.yaml}
    set: {controller.adaptive.qp.gain_fall_weight: 3.0e+7, controller.adaptive.qp.fallback_solver: clarabel}
    grid:
      push_force: [250.0]
  - name: rate_3e6_fall_3e7
    scenario: {file: ../../scenarios/fall_two_obstacles.yaml}
    set: {controller.adaptive.qp.gain_rate_weight: 3.0e+6, controller.adaptive.qp.gain_fall_weight: 3.0e+7, controller.adaptive.qp.fallback_solver: clarabel}
    grid:
      push_force: [250.0]
  - name: rate_1e7_fall_1e8
    scenario: {file: ../../scenarios/fall_two_obstacles.yaml}
    set: {controller.adaptive.qp.gain_rate_weight: 1.0e+7, controller.adaptive.qp.gain_fall_weight: 1.0e+8, controller.adaptive.qp.fallback_solver: clarabel}
    grid:
      push_force: [250.0]
  - name: rate_3e7
    scenario: {file: ../../scenarios/fall_two_obstacles.yaml}
    set: {controller.adaptive.qp.gain_rate_weight: 3.0e+7, controller.adaptive.qp.fallback_solver: clarabel}
    grid:
      push_force: [250.0]
  - name: rate_3e7_damper_3000
    scenario: {file: ../../scenarios/fall_two_obstacles.yaml}
    set: {controller.adaptive.qp.gain_rate_weight: 3.0e+7, controller.adaptive.qp.fallback_solver: clarabel, controller.adaptive.limit_damper_weight: 3000.0}
    grid:
      push_force: [242.5, 250.0, 257.5]
