gains:
  k1: 1.62689
  k2: 0.573707
  k3: 0.862371
  k4: 4.17457
  k5: 28.8148
tuning:
  procedure: iasbrr_bringup.tuning
  tuned_on: ihsmc
  budget: 40
  seed: 0
  tasks:
  - p2p
  - line
  - circle
  objective: mean log(ISE, IAE, ITAE, ITSE) over tasks
  best_score: 0.7152484523578783
  shipped_score: 1.3411243926964886
  fell: 16
