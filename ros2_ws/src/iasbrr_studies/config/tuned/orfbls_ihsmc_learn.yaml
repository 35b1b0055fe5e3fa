gains:
  k1: 1.80046
  k2: 0.309602
  k3: 0.546905
  k4: 8.66082
tuning:
  procedure: iasbrr_studies.tuning
  tuned_on: orfbls_ihsmc_learn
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
  best_score: 1.4963767522473612
  shipped_score: .inf
  fell: 114
