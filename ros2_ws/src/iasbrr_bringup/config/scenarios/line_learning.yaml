# line with the learner settings (scripts/learning_study.py, docs/results-learning.md):
# normalised inputs, an initialisation that gives every group a gradient, a bounded adaptation
# signal, rates x1000 with leakage, a switching gain that starts at the paper's and shrinks to
# one sized to the residual, bounded errors in the sliding surfaces, and the lean reference with
# lean-based neighbour accelerations (docs/design.md, "A learner that can learn").
# Everything else is the shipped line.yaml.
# Straight-line tracking of a triangular formation (paper Sec. IV, first simulation).
# Values the paper leaves unsaid (robot parameters, topology, offsets, trajectory, uncertainty,
# sgn smoothing, ORFBLs rules) are this project's choices; docs/design.md says why.
fileversion: 1
name: line_learning
seed: 0
duration: 20.0          # [s]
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

controller:             # the settings scripts/learning_study.py recommends (ours)
  name: orfbls_ihsmc
  solve: distributed
  gains:
    {k1: 2.0, k2: 0.3467, k3: 0.8667, k4: 10.5, sign_policy: fixed, sgn_width: 0.05,
     k5: 0.0055,                  # the paper's 5.5 x 0.001: sized to the residual, not to xi
     lean_reference: filtered,    # theta* from the needed acceleration, command-filtered
     tilt_max: 0.1, filter_omega: 10.0,
     nb_accel: lean,              # neighbours' accelerations from their measured lean
     e3_bound: 0.2, e4_bound: 0.1,  # bounded errors in S2, S3: a bounded lean demand
     k5_initial: 5.5, k5_decay: 2.0}  # k5 starts at the paper's 5.5, decays to the 0.0055
  orfbls:
    n_inputs: 4
    n_subsystems: 5
    n_rules: 3
    n_enhancement: 5
    input_scale: [0.02, 0.05, 0.2, 0.1]   # expected ranges of e1 [rad], e2 [rad/s], e3 [m], e4 [m/s]
    init_output_weight: 1.0               # W_o = 1: every parameter group has a gradient
    init_alpha_scale: 0.01
    adapt_limit: 0.005                    # adapt with clip(S3, -0.005, 0.005)
    leakage: 0.0001                       # sigma-modification against drift (1e-3 costs ITAE)
    learning_rates: {W_o: 50.0, W_sub: 50.0, W_out: 50.0, beta: 50.0, alpha: 50.0,
                     c: 0.05, sigma: 0.05}   # the paper's 0.05 x 1000; centres, widths x 1
