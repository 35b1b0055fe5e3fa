bsmc:
  c1: 0.811707
  c2: 0.77057
  c3: 4.51185
  k4: 7.68289
  k5: 6.68917
  tilt_max: 0.256767
  filter_omega: 8.64035
tuning:
  procedure: iasbrr_bringup.tuning
  tuned_on: bsmc
  budget: 40
  seed: 0
  tasks:
  - p2p
  - line
  - circle
  objective: mean log(ISE, IAE, ITAE, ITSE) over tasks
  best_score: -0.2945644187082632
  shipped_score: -0.010075825668724522
  fell: 11
