gains:
  k1: 3.21763
  k2: 0.500315
  k3: 0.628144
  k4: 14.8725
  k5: 8.85253
tuning:
  procedure: iasbrr_studies.tuning
  tuned_on: orfbls_ihsmc_ff_k5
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
  best_score: -0.021472185588674992
  shipped_score: 0.3560699130056176
  fell: 118
