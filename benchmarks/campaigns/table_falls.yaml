# The suite's 30 table falls (same seed and draws as scenarios/campaigns/fall_suite.yaml),
# adaptive only, for ablations of the obstacle falls without the whole suite:
#   fall-diagram sweep benchmarks/campaigns/table_falls.yaml --workers 2 --out out/table_falls
#   fall-diagram sweep benchmarks/campaigns/table_falls.yaml --workers 2 \
#       --set controller.adaptive.contact_normals=surface --out out/table_falls_normals
# docs/reproduction.md ("Contact normals on walls") has the numbers.
table_falls:
  methods: [adaptive]
  duration: 7.0
  run_time_limit: 600.0
  families:
  - name: tables
    scenario: {file: ../../scenarios/fall_table.yaml}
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
# Backward falls onto a table, outside the suite (another seed, pushes from the back
# half only): the arms' reach on raised surfaces behind the back (`reach_surfaces:
# behind`, the default) against the reach on walls only. docs/tasks.md ("Walls") has
# the numbers:
#   fall-diagram sweep benchmarks/campaigns/table_falls.yaml --campaign backward --workers 2 --out out/tables_back
#   fall-diagram sweep benchmarks/campaigns/table_falls.yaml --campaign backward_walls_only --workers 2 --out out/tables_back_walls
backward:
  methods: [adaptive]
  duration: 7.0
  run_time_limit: 600.0
  families:
  - name: tables_back
    scenario: {file: ../../scenarios/fall_table.yaml}
    obstacle: {name: table, size: [0.6, 1.2, 0.75], landing_faces: [top],
               color: [0.55, 0.4, 0.25, 1.0]}
    samples: 30
    seed: 13
    random:
      push_azimuth_deg: {uniform: [90.0, 270.0]}
      push_force: {uniform: [150.0, 300.0]}
      obstacle_distance: {uniform: [0.3, 0.8]}
      obstacle_bearing_deg: {uniform: [-30.0, 30.0]}
      obstacle_height: {uniform: [0.6, 0.9]}
backward_walls_only:
  methods: [adaptive]
  duration: 7.0
  run_time_limit: 600.0
  families:
  - name: tables_back
    scenario: {file: ../../scenarios/fall_table.yaml}
    set: {controller.reshaping.reach_surfaces: walls}
    obstacle: {name: table, size: [0.6, 1.2, 0.75], landing_faces: [top],
               color: [0.55, 0.4, 0.25, 1.0]}
    samples: 30
    seed: 13
    random:
      push_azimuth_deg: {uniform: [90.0, 270.0]}
      push_force: {uniform: [150.0, 300.0]}
      obstacle_distance: {uniform: [0.3, 0.8]}
      obstacle_bearing_deg: {uniform: [-30.0, 30.0]}
      obstacle_height: {uniform: [0.6, 0.9]}
