gains:
  k1: 2.27534
  k2: 0.388234
  k3: 0.824199
  k4: 12.8649
  k5: 6.52132
tuning:
  procedure: iasbrr_studies.tuning
  tuned_on: orfbls_ihsmc
  rounds: 5
  budget: 200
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
  - 'gate_30_p2p_tree_offsets_6: nobody falls'
  - 'gate_38_circle_chain_line_4: nobody falls'
  - 'gate_39_p2p_tree_line_4: nobody falls'
  - 'gate_41_circle_tree_line_7: nobody falls'
  - 'gate_46_line_chain_v_4: nobody falls'
  - 'gate_54_p2p_chain_wedge_4: nobody falls'
  best_score: 1.3601466946348049
  shipped_score: .inf
  fell: 171
