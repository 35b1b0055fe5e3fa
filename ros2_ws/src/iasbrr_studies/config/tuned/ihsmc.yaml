gains:
  k1: 2.78865
  k2: 0.667095
  k3: 0.777473
  k4: 5.15994
  k5: 9.79693
tuning:
  procedure: iasbrr_studies.tuning
  tuned_on: ihsmc
  budget: 40
  seed: 0
  tasks:
  - p2p
  - line
  - circle
  objective: mean log(ISE, IAE, ITAE, ITSE) over tasks
  gate: team_12 on p2p stays upright
  best_score: 1.0891496293442244
  shipped_score: 1.3411243926964886
  fell: 28
