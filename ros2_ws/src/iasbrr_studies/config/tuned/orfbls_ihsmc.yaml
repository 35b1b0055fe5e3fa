gains:
  k1: 2.67076
  k2: 0.641587
  k3: 0.76217
  k4: 4.44278
  k5: 9.90344
tuning:
  procedure: iasbrr_studies.tuning
  tuned_on: orfbls_ihsmc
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
  best_score: 1.0824352424795072
  shipped_score: 1.3411131195509587
  fell: 101
