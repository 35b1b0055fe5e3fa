gains:
  k1: 5.21438
  k2: 0.731218
  k3: 0.944539
  k4: 4.20403
  k5: 5.72463
tuning:
  procedure: iasbrr_studies.tuning
  tuned_on: ihsmc_ff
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
  best_score: -0.04329125040322931
  shipped_score: 0.43783129174351393
  fell: 122
