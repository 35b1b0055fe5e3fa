gains:
  k1: 1.65216
  k2: 0.174497
  k3: 0.287559
  k4: 149.491
tuning:
  procedure: iasbrr_studies.tuning
  tuned_on: orfbls_ihsmc_ff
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
  best_score: 0.4828219692684905
  shipped_score: .inf
  fell: 82
