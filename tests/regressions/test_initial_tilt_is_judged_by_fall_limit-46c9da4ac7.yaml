# robots[2].initial.tilt: [0, -1000] was accepted and the run fell at t = 0
test: test_scenario_properties::test_initial_tilt_is_judged_by_fall_limit
kwargs:
  fall_limit: 0.5
  case: !!python/tuple
  - 2
  - 1
  - -1000
