# Stance ablations over the fall suite's 100 drops (same seed: the same falls in every
# family, and the same as the suite's `drops`, whose adaptive rows are the defaults),
# adaptive only. docs/reproduction.md, "Stance ablations", has the numbers:
#   fall-diagram sweep benchmarks/campaigns/stance_ablations.yaml --workers 2 --out out/stance_ablations
stance_ablations:
  methods: [adaptive]
  duration: 7.0
  run_time_limit: 600.0
  families:
  # the paper's gain QP for the whole landing
  - name: stance_off
    scenario: {file: ../../scenarios/drop_1m.yaml, name: drop_1m}
    samples: 100
    seed: 1
    set: {controller.adaptive.stance.enabled: false}
    random:
      drop_height: {uniform: [0.3, 1.5]}
      base_tilt: {uniform: [0.0, 0.15]}
      base_tilt_azimuth_deg: {uniform: [-180.0, 180.0]}
      base_speed: {uniform: [0.0, 0.8]}
      base_velocity_azimuth_deg: {uniform: [-180.0, 180.0]}
  # after 20 ms, the stiff PD back to the frozen posture
  - name: stiffen
    scenario: {file: ../../scenarios/drop_1m.yaml, name: drop_1m}
    samples: 100
    seed: 1
    set: {controller.adaptive.stance.mode: stiffen}
    random:
      drop_height: {uniform: [0.3, 1.5]}
      base_tilt: {uniform: [0.0, 0.15]}
      base_tilt_azimuth_deg: {uniform: [-180.0, 180.0]}
      base_speed: {uniform: [0.0, 0.8]}
      base_velocity_azimuth_deg: {uniform: [-180.0, 180.0]}
  # the stance starts after 50 ms and once the CoM has stopped descending
  - name: long_absorb
    scenario: {file: ../../scenarios/drop_1m.yaml, name: drop_1m}
    samples: 100
    seed: 1
    set: {controller.adaptive.stance.absorb_time: 0.05, controller.adaptive.stance.absorbed_com_velocity: -0.05}
    random:
      drop_height: {uniform: [0.3, 1.5]}
      base_tilt: {uniform: [0.0, 0.15]}
      base_tilt_azimuth_deg: {uniform: [-180.0, 180.0]}
      base_speed: {uniform: [0.0, 0.8]}
      base_velocity_azimuth_deg: {uniform: [-180.0, 180.0]}
# The stance's torso returns upright at torso_kp 10 / s^2 (its natural frequency 3.2 rad/s,
# the linear inverted pendulum's omega = sqrt(g / h) being about 3.5 rad/s) instead of 50:
#   fall-diagram sweep benchmarks/campaigns/stance_ablations.yaml --campaign stance_torso_kp --workers 2 --out out/stance_torso_kp
stance_torso_kp:
  methods: [adaptive]
  duration: 7.0
  run_time_limit: 600.0
  families:
  - name: drops
    scenario: {file: ../../scenarios/drop_1m.yaml, name: drop_1m}
    samples: 100
    seed: 1
    set: {controller.adaptive.stance.torso_kp: 10.0}
    random:
      drop_height: {uniform: [0.3, 1.5]}
      base_tilt: {uniform: [0.0, 0.15]}
      base_tilt_azimuth_deg: {uniform: [-180.0, 180.0]}
      base_speed: {uniform: [0.0, 0.8]}
      base_velocity_azimuth_deg: {uniform: [-180.0, 180.0]}
# The stance's foot task (docs/reproduction.md, "Stance ablations"): the former one (kp 100,
# weight 10, no horizontal hold), and the current kp and weight without the hold; the
# current defaults are the fall suite's own drops:
#   fall-diagram sweep benchmarks/campaigns/stance_ablations.yaml --campaign stance_foot_task --workers 2 --out out/stance_foot_task
stance_foot_task:
  methods: [adaptive]
  duration: 7.0
  run_time_limit: 600.0
  families:
  - name: former_foot_task
    scenario: {file: ../../scenarios/drop_1m.yaml, name: drop_1m}
    samples: 100
    seed: 1
    set: {controller.adaptive.stance.foot_kp: 100.0, controller.adaptive.stance.foot_weight: 10.0,
          controller.adaptive.stance.foot_hold_xy: false}
    random:
      drop_height: {uniform: [0.3, 1.5]}
      base_tilt: {uniform: [0.0, 0.15]}
      base_tilt_azimuth_deg: {uniform: [-180.0, 180.0]}
      base_speed: {uniform: [0.0, 0.8]}
      base_velocity_azimuth_deg: {uniform: [-180.0, 180.0]}
  - name: no_hold
    scenario: {file: ../../scenarios/drop_1m.yaml, name: drop_1m}
    samples: 100
    seed: 1
    set: {controller.adaptive.stance.foot_hold_xy: false}
    random:
      drop_height: {uniform: [0.3, 1.5]}
      base_tilt: {uniform: [0.0, 0.15]}
      base_tilt_azimuth_deg: {uniform: [-180.0, 180.0]}
      base_speed: {uniform: [0.0, 0.8]}
      base_velocity_azimuth_deg: {uniform: [-180.0, 180.0]}
# The stance's torso-upright task an order of magnitude below its CoM task (torso_weight 1
# against com_weight 10, instead of 10 and 10): balance first, as a whole-body controller's
# task priorities would have it:
#   fall-diagram sweep benchmarks/campaigns/stance_ablations.yaml --campaign stance_torso_weight --workers 2 --out out/stance_torso_weight
stance_torso_weight:
  methods: [adaptive]
  duration: 7.0
  run_time_limit: 600.0
  families:
  - name: drops
    scenario: {file: ../../scenarios/drop_1m.yaml, name: drop_1m}
    samples: 100
    seed: 1
    set: {controller.adaptive.stance.torso_weight: 1.0}
    random:
      drop_height: {uniform: [0.3, 1.5]}
      base_tilt: {uniform: [0.0, 0.15]}
      base_tilt_azimuth_deg: {uniform: [-180.0, 180.0]}
      base_speed: {uniform: [0.0, 0.8]}
      base_velocity_azimuth_deg: {uniform: [-180.0, 180.0]}
# The same choice on 60 drops the suite does not have (the drops family's distribution,
# another seed), stiff and adaptive, the defaults and torso_weight 1 (stiff's runs are the
# same in both families: the stance acts in the adaptive method only):
#   fall-diagram sweep benchmarks/campaigns/stance_ablations.yaml --campaign stance_torso_weight_heldout --workers 2 --out out/stance_torso_weight_heldout
stance_torso_weight_heldout:
  methods: [stiff, adaptive]
  duration: 7.0
  run_time_limit: 600.0
  families:
  - name: defaults
    scenario: {file: ../../scenarios/drop_1m.yaml, name: drop_1m}
    samples: 60
    seed: 11
    random:
      drop_height: {uniform: [0.3, 1.5]}
      base_tilt: {uniform: [0.0, 0.15]}
      base_tilt_azimuth_deg: {uniform: [-180.0, 180.0]}
      base_speed: {uniform: [0.0, 0.8]}
      base_velocity_azimuth_deg: {uniform: [-180.0, 180.0]}
  - name: torso_weight_1
    scenario: {file: ../../scenarios/drop_1m.yaml, name: drop_1m}
    samples: 60
    seed: 11
    set: {controller.adaptive.stance.torso_weight: 1.0}
    random:
      drop_height: {uniform: [0.3, 1.5]}
      base_tilt: {uniform: [0.0, 0.15]}
      base_tilt_azimuth_deg: {uniform: [-180.0, 180.0]}
      base_speed: {uniform: [0.0, 0.8]}
      base_velocity_azimuth_deg: {uniform: [-180.0, 180.0]}
# The stance's torso task with a slower stiffness on the forward/backward lean alone
# (stance.torso_pitch_kp 10; torso_kp 50 stays on the sideways lean): the suite's 100
# drops (`drops`; the suite's adaptive rows are the defaults) and the 60 held-out drops
# of seed 11 (`heldout`, stiff and adaptive; their defaults: stance_torso_weight_heldout):
#   fall-diagram sweep benchmarks/campaigns/stance_ablations.yaml --campaign stance_torso_pitch_kp --workers 2 --out out/stance_torso_pitch_kp
stance_torso_pitch_kp:
  methods: [adaptive]
  duration: 7.0
  run_time_limit: 600.0
  families:
  - name: drops
    scenario: {file: ../../scenarios/drop_1m.yaml, name: drop_1m}
    samples: 100
    seed: 1
    set: {controller.adaptive.stance.torso_pitch_kp: 10.0}
    random:
      drop_height: {uniform: [0.3, 1.5]}
      base_tilt: {uniform: [0.0, 0.15]}
      base_tilt_azimuth_deg: {uniform: [-180.0, 180.0]}
      base_speed: {uniform: [0.0, 0.8]}
      base_velocity_azimuth_deg: {uniform: [-180.0, 180.0]}
  - name: heldout
    scenario: {file: ../../scenarios/drop_1m.yaml, name: drop_1m}
    samples: 60
    seed: 11
    set: {controller.adaptive.stance.torso_pitch_kp: 10.0}
    random:
      drop_height: {uniform: [0.3, 1.5]}
      base_tilt: {uniform: [0.0, 0.15]}
      base_tilt_azimuth_deg: {uniform: [-180.0, 180.0]}
      base_speed: {uniform: [0.0, 0.8]}
      base_velocity_azimuth_deg: {uniform: [-180.0, 180.0]}
