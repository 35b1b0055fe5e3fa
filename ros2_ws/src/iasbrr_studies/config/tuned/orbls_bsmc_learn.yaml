bsmc:
  c1: 0.980779
  c2: 1.03089
  c3: 25.5764
  k4: 5.65215
  k5: 5.31329
  tilt_max: 0.1234
  filter_omega: 9.56562
tuning:
  procedure: iasbrr_studies.tuning
  tuned_on: orbls_bsmc_learn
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
  best_score: -0.37307275101791076
  shipped_score: -0.21590696826971867
  fell: 117
