gains:
  k1: 2.78865
  k2: 0.667095
  k3: 0.777473
  k4: 5.15994
tuning:
  procedure: iasbrr_studies.tuning
  tuned_on: orfbls_ihsmc_ff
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
  best_score: -0.25021861294743464
  shipped_score: .inf
  fell: 65
