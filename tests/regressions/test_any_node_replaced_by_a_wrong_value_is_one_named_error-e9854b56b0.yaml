# controller.orfbls.n_inputs: 9223372036854775808 raised OverflowError / allocated (1.0,) * n_inputs
test: test_scenario_properties::test_any_node_replaced_by_a_wrong_value_is_one_named_error
kwargs:
  base: !!python/tuple
  - fileversion: 1
    name: p2p
    seed: 0
    duration: 25.0
    control_rate: 1000.0
    plant_substeps: 2
    fall_limit: 0.5
    robots:
    - name: robot_1
      initial:
        position:
        - 0.75
        - 0.15
        tilt:
        - 0.02
        - -0.01
    - name: robot_2
      initial:
        position:
        - -0.55
        - 0.65
        tilt:
        - -0.01
        - 0.02
    - name: robot_3
      initial:
        position:
        - -0.2
        - -0.8
        tilt:
        - 0.0
        - 0.015
    formation:
      shape: triangle
      side: 1.0
      heading: 0.0
    graph:
      edges:
      - - robot_1
        - robot_2
      - - robot_1
        - robot_3
      pinned:
      - robot_1
    trajectory:
      type: p2p
      start:
      - 0.0
      - 0.0
      goal:
      - 3.0
      - 2.0
      t0: 1.0
      T: 12.0
    plant:
      preset: kugle
      uncertainty:
        body_mass: 0.15
        ball_mass: 0.05
        com_height: 0.08
        body_inertia: 0.1
        friction:
          b_m: 0.005
          b_k: 0.01
          b_b: 0.005
          c_m: 0.02
          c_k: 0.01
          coulomb_eps: 0.01
        gyro_momentum: 0.3
      sensor_noise:
        x: 0.0
        theta: 0.0
        v: 0.0
        omega: 0.0
    controller:
      name: orfbls_ihsmc
      solve: distributed
      gains:
        k1: 2.0
        k2: 0.3467
        k3: 0.8667
        k4: 10.5
        k5: 5.5
        sign_policy: fixed
        sgn_width: 0.05
      orfbls:
        n_inputs: 4
        n_subsystems: 5
        n_rules: 3
        n_enhancement: 5
  - !!python/tuple
    - controller
    - orfbls
    - n_inputs
  value: 9223372036854775808
