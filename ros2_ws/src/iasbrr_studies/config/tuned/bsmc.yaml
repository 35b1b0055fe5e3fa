bsmc:
  c1: 0.787375
  c2: 1.09686
  c3: 7.49054
  k4: 5.70186
  k5: 5.31531
  tilt_max: 0.10315
  filter_omega: 7.4417
tuning:
  procedure: iasbrr_studies.tuning
  tuned_on: bsmc
  budget: 40
  seed: 0
  tasks:
  - p2p
  - line
  - circle
  objective: mean log(ISE, IAE, ITAE, ITSE) over tasks
  gate: team_12 on p2p stays upright
  best_score: -0.19293000015786266
  shipped_score: -0.010075825668724522
  fell: 13
