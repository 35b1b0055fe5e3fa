bsmc:
  c1: 0.909238
  c2: 0.872463
  c3: 24.9771
  k4: 8.01675
  k5: 6.8853
  tilt_max: 0.0902058
  filter_omega: 11.616
tuning:
  procedure: iasbrr_studies.tuning
  tuned_on: orbls_bsmc_learn
  rounds: 3
  budget: 120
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
  best_score: -0.3292837155437848
  shipped_score: -0.21590696826971867
  fell: 66
