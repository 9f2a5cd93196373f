# The suite's 48 pushes (16 directions x 100/200/300 N), adaptive only, with the gain QP's
# engagement floor raised from 0.2 to 0.5 K_max: does a stiffer least stiffness of the arms
# at the hands' impact keep the trunk up? docs/reproduction.md ("Push falls") has the
# numbers against the suite's own adaptive and stiff runs:
#   fall-diagram sweep benchmarks/campaigns/push_arm_floor.yaml --workers 2 --out out/push_arm_floor
push_arm_floor:
  methods: [adaptive]
  duration: 7.0
  run_time_limit: 600.0
  families:
  - name: floor05
    scenario: {file: ../../scenarios/push_forward.yaml}
    set: {controller.adaptive.qp.engagement_floor: 0.5}
    grid:
      push_azimuth_deg: [0.0, 22.5, 45.0, 67.5, 90.0, 112.5, 135.0, 157.5, 180.0, 202.5,
                         225.0, 247.5, 270.0, 292.5, 315.0, 337.5]
      push_force: [100.0, 200.0, 300.0]
