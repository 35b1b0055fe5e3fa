gains:
  k1: 2.52495
  k2: 0.7253
  k3: 0.75661
  k4: 4.06149
  k5: 16.9291
tuning:
  procedure: iasbrr_studies.tuning
  tuned_on: orfbls_ihsmc_ff_k5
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
  best_score: -0.3781875062361261
  shipped_score: 0.3560699130056176
  fell: 93
