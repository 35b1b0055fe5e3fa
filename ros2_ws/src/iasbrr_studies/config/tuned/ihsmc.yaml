gains:
  k1: 2.0
  k2: 0.3467
  k3: 0.8667
  k4: 10.5
  k5: 5.5
tuning:
  procedure: iasbrr_studies.tuning
  tuned_on: ihsmc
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
  best_score: 1.34112439269649
  shipped_score: 1.34112439269649
  fell: 135
