bsmc:
  c1: 0.846952
  c2: 1.0906
  c3: 20.5144
  k4: 7.53627
  k5: 5.52384
  tilt_max: 0.109528
  filter_omega: 9.72151
tuning:
  procedure: iasbrr_studies.tuning
  tuned_on: orbls_bsmc_learn
  rounds: 4
  budget: 160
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
  - 'gate_09_p2p_chain_v_4: nobody falls'
  - 'gate_54_p2p_chain_wedge_4: nobody falls'
  best_score: -0.36030529861935606
  shipped_score: -0.21590696826971867
  fell: 92
