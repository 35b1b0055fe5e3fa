bsmc:
  c1: 0.989224
  c2: 0.777209
  c3: 13.34
  k4: 16.5386
  k5: 9.10756
  tilt_max: 0.0529496
  filter_omega: 11.9769
tuning:
  procedure: iasbrr_studies.tuning
  tuned_on: bsmc_lean
  rounds: 6
  budget: 240
  seed: 0
  tasks:
  - p2p
  - line
  - circle
  objective: mean log(ISE, IAE, ITAE, ITSE) over tasks
  gate:
  - team_12 on p2p passes
  - noise on p2p passes
  - noise on line passes
  - noise on circle passes
  - '36 drawn cases (heldout.draw_case seed 9311, draws 0, 1, 2, 3, 4, 5, 6, 7, 8,
    9, 10, 11, 12, 13, 14, 15, 16, 17, 18, 19, 20, 21, 22, 23, 24, 25, 26, 27, 28,
    29, 30, 38, 39, 41, 46, 54): nobody falls where the shipped gains stay up'
  best_score: -0.34574537904535624
  shipped_score: -0.2855646063773869
  fell: 138
