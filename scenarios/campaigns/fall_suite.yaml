# The standard fall suite: 208 falls, each with the four gain strategies (832 runs).
#   fall-diagram sweep scenarios/campaigns/fall_suite.yaml --workers 2
# Its report is docs/fall_suite.md (the table every change of the controller is judged by).
# Each run ends once the robot is at rest, or at 7 s. docs/campaigns.md explains the fields.
fall_suite:
  methods: [stiff, oneshot, zero, adaptive]
  duration: 7.0
  run_time_limit: 600.0
  families:
  # Feet-first drops (section VI generalised): height, tilt and horizontal speed at release.
  - name: drops
    scenario: {file: ../drop_1m.yaml, name: drop_1m}
    samples: 100
    seed: 1
    random:
      drop_height: {uniform: [0.3, 1.5]}
      base_tilt: {uniform: [0.0, 0.15]}
      base_tilt_azimuth_deg: {uniform: [-180.0, 180.0]}
      base_speed: {uniform: [0.0, 0.8]}
      base_velocity_azimuth_deg: {uniform: [-180.0, 180.0]}
  # Standing pushes on the torso, 0.2 s long, in 16 directions at three magnitudes.
  - name: pushes
    scenario: {file: ../push_forward.yaml}
    grid:
      push_azimuth_deg: [0.0, 22.5, 45.0, 67.5, 90.0, 112.5, 135.0, 157.5, 180.0, 202.5,
                         225.0, 247.5, 270.0, 292.5, 315.0, 337.5]
      push_force: [100.0, 200.0, 300.0]
  # Pushed towards a wall (3 m wide, 2 m high) ahead, at a random distance and bearing.
  - name: walls
    scenario: {file: ../fall_wall.yaml}
    obstacle: {size: [0.1, 3.0, 2.0], landing_faces: [back], color: [0.7, 0.7, 0.75, 1.0]}
    samples: 30
    seed: 2
    random:
      push_azimuth_deg: {uniform: [-180.0, 180.0]}
      push_force: {uniform: [150.0, 300.0]}
      obstacle_distance: {uniform: [0.5, 1.0]}
      obstacle_bearing_deg: {uniform: [-30.0, 30.0]}
  # Pushed towards a table (0.6 x 1.2 m top) at a random distance, bearing and height.
  - name: tables
    scenario: {file: ../fall_table.yaml}
    obstacle: {name: table, size: [0.6, 1.2, 0.75], landing_faces: [top],
               color: [0.55, 0.4, 0.25, 1.0]}
    samples: 30
    seed: 3
    random:
      push_azimuth_deg: {uniform: [-180.0, 180.0]}
      push_force: {uniform: [150.0, 300.0]}
      obstacle_distance: {uniform: [0.3, 0.8]}
      obstacle_bearing_deg: {uniform: [-30.0, 30.0]}
      obstacle_height: {uniform: [0.6, 0.9]}
