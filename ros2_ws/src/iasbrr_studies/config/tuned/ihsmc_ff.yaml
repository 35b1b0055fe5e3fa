gains:
  k1: 2.4929
  k2: 0.660794
  k3: 0.75394
  k4: 3.92581
  k5: 15.2403
tuning:
  procedure: iasbrr_studies.tuning
  tuned_on: ihsmc_ff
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
  best_score: -0.40202351862149316
  shipped_score: 0.43783129174351393
  fell: 76
