# Straight-line tracking of a triangular formation with obstacles (paper Sec. IV, second simulation).
# Values the paper leaves unsaid (robot parameters, topology, offsets, trajectory, uncertainty,
# sgn smoothing, ORFBLs rules) are this project's choices; docs/design.md says why.
fileversion: 1
name: line_obstacles
seed: 0
duration: 40.0          # [s], the team is back in formation after the cart has passed
control_rate: 1000.0    # [Hz]
plant_substeps: 2       # RK4 sub-steps per control period
fall_limit: 0.5         # |theta| that counts as a fall [rad]

robots:                 # initial states away from the formation targets at t = 0
  - name: robot_1
    initial: {position: [0.75, 0.15], tilt: [0.02, -0.01]}
  - name: robot_2
    initial: {position: [-0.55, 0.65], tilt: [-0.01, 0.02]}
  - name: robot_3
    initial: {position: [-0.2, -0.8], tilt: [0.0, 0.015]}

formation: {shape: triangle, side: 1.0, heading: 0.0}     # leader at the centroid [m]

graph:                  # robot_2 and robot_3 receive robot_1's state; robot_1 hears the leader
  edges: [[robot_1, robot_2], [robot_1, robot_3]]
  pinned: [robot_1]

trajectory: {type: line, start: [0.0, 0.0], velocity: [0.3, 0.15], t0: 1.0, ramp: 3.0}   # [m], [m/s], [s]

plant:
  preset: kugle
  uncertainty:          # the true plant differs from the controller's nominal model
    body_mass: 0.15     # relative variations
    ball_mass: 0.05
    com_height: 0.08
    body_inertia: 0.10
    friction: {b_m: 0.005, b_k: 0.01, b_b: 0.005, c_m: 0.02, c_k: 0.01, coulomb_eps: 0.01}
    gyro_momentum: 0.3  # flywheel h = J_f Omega [N m s]
  sensor_noise: {x: 0.0, theta: 0.0, v: 0.0, omega: 0.0}

controller:
  name: orfbls_ihsmc
  solve: distributed
  gains: {k1: 2.0, k2: 0.3467, k3: 0.8667, k4: 10.5, k5: 5.5, sign_policy: fixed, sgn_width: 0.05}
  orfbls: {n_inputs: 4, n_subsystems: 5, n_rules: 3, n_enhancement: 5}

obstacles:              # the paper's second simulation: avoidance with the formation kept
  field:                # detection at the virtual leader: its shift moves the whole triangle
    strategy: formation
    rho0_oa: 0.65       # safe radius [m]; leader clearance counts obstacle + robot + formation radius
    K_oa: 0.0687        # gain [m^4]: 1.0 m shift at clearance rho0_oa/2
    filter_omega: 1.5   # shift filter natural frequency [rad/s]
    max_rate: 0.4       # bound on the shift rate [m/s]
    max_accel: 0.3      # bound on the shift acceleration [m/s^2]: robots tolerate a few tenths
  list:
    - {name: pillar, position: [2.46, 1.789], radius: 0.3}    # static [m], 0.5 m left of the path at 3 m
    - {name: cart, position: [8.083, -0.513], radius: 0.25, motion: linear, velocity: [-0.0894, 0.1789]}
                       # 0.2 m/s across the path (right to left), crossing it at 7 m ~3 s before
                       # the leader (t ~ 20 s); > 4 m away by the end
