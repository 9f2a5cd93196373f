# The smoke campaign: 8 short runs over every family of the fall suite (what the tests run).
#   fall-diagram sweep scenarios/campaigns/smoke.yaml --workers 2
# Each run ends at rest or at 3 s of simulated time. docs/campaigns.md explains the fields.
smoke:
  methods: [stiff, adaptive]
  duration: 3.0
  # generous: the tests run it beside other test files (and Ray's start) on two cores
  run_time_limit: 600.0
  families:
  - name: drops          # feet first from 0.6 m, tilted and moving: every method
    scenario: {file: ../drop_1m.yaml, name: drop_1m}
    methods: [stiff, oneshot, zero, adaptive]
    set: {drop_height: 0.6, base_tilt: 0.05, base_tilt_azimuth_deg: 30.0, base_speed: 0.2,
          base_velocity_azimuth_deg: 30.0}
  - name: pushes         # pushed backwards: a back fall onto the hands
    scenario: {file: ../push_forward.yaml}
    set: {push_azimuth_deg: 180.0, push_force: 250.0}
  - name: nofall         # a push the robot stands: no impact, no fall, no QP tick
    scenario: {file: ../push_forward.yaml}
    methods: [adaptive]
    set: {push_azimuth_deg: 45.0, push_force: 30.0}
  - name: walls          # pushed towards a wall 0.7 m away, a little to the left
    scenario: {file: ../fall_wall.yaml}
    methods: [adaptive]
    obstacle: {size: [0.1, 3.0, 2.0], landing_faces: [back]}
    set: {push_azimuth_deg: 0.0, push_force: 250.0, obstacle_distance: 0.7,
          obstacle_bearing_deg: 10.0}
