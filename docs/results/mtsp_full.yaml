name: mtsp
description: >-
  Ch. 5.4 (L1508-L1531) open mTSP with per-robot depots, r_c 5 m, 5 m/s, particles
  100/80/60 %; the four map/task settings (mtsp_30a, mtsp_30b, mtsp_90, mtsp_150 as
  fields), one fault for teams of 2-5 and two for 3-5 (to 80 %, 60 % or stopped);
  mcts and mtsp_epistemic vs the backtracking baseline (Fig. 5.7), plus mcts with
  delta = 0 (the makespan-optimal plan, no interaction reward) to separate the plan
  from the replanning. This run: every cell of eval/studies/mtsp.yaml on fresh episode
  seeds 300-314 (never used while developing: the completion grid used 0-4, the
  time-boxed run 100-104, the previous study and this round's debugging 200-223).
scenario: mtsp
cells:
  - {n_robots: 2, n_faults: 1, map_seed: 1001}
  - {n_robots: 3, n_faults: 1, map_seed: 1001}
  - {n_robots: 3, n_faults: 2, map_seed: 1001}
  - {n_robots: 4, n_faults: 1, map_seed: 1001}
  - {n_robots: 4, n_faults: 2, map_seed: 1001}
  - {n_robots: 5, n_faults: 1, map_seed: 1001}
  - {n_robots: 5, n_faults: 2, map_seed: 1001}
  - {n_robots: 2, n_faults: 1, map_seed: 1002}
  - {n_robots: 3, n_faults: 1, map_seed: 1002}
  - {n_robots: 3, n_faults: 2, map_seed: 1002}
  - {n_robots: 4, n_faults: 1, map_seed: 1002}
  - {n_robots: 4, n_faults: 2, map_seed: 1002}
  - {n_robots: 5, n_faults: 1, map_seed: 1002}
  - {n_robots: 5, n_faults: 2, map_seed: 1002}
  - {n_robots: 2, n_faults: 1, width: 90.0, height: 90.0, cell_size: 2.0, n_tasks: 30, max_tasks: 30, max_time: 600.0, map_seed: 1003}
  - {n_robots: 3, n_faults: 1, width: 90.0, height: 90.0, cell_size: 2.0, n_tasks: 30, max_tasks: 30, max_time: 600.0, map_seed: 1003}
  - {n_robots: 3, n_faults: 2, width: 90.0, height: 90.0, cell_size: 2.0, n_tasks: 30, max_tasks: 30, max_time: 600.0, map_seed: 1003}
  - {n_robots: 4, n_faults: 1, width: 90.0, height: 90.0, cell_size: 2.0, n_tasks: 30, max_tasks: 30, max_time: 600.0, map_seed: 1003}
  - {n_robots: 4, n_faults: 2, width: 90.0, height: 90.0, cell_size: 2.0, n_tasks: 30, max_tasks: 30, max_time: 600.0, map_seed: 1003}
  - {n_robots: 5, n_faults: 1, width: 90.0, height: 90.0, cell_size: 2.0, n_tasks: 30, max_tasks: 30, max_time: 600.0, map_seed: 1003}
  - {n_robots: 5, n_faults: 2, width: 90.0, height: 90.0, cell_size: 2.0, n_tasks: 30, max_tasks: 30, max_time: 600.0, map_seed: 1003}
  - {n_robots: 2, n_faults: 1, width: 150.0, height: 150.0, cell_size: 3.0, n_tasks: 50, max_tasks: 50, max_time: 900.0, map_seed: 1004}
  - {n_robots: 3, n_faults: 1, width: 150.0, height: 150.0, cell_size: 3.0, n_tasks: 50, max_tasks: 50, max_time: 900.0, map_seed: 1004}
  - {n_robots: 3, n_faults: 2, width: 150.0, height: 150.0, cell_size: 3.0, n_tasks: 50, max_tasks: 50, max_time: 900.0, map_seed: 1004}
  - {n_robots: 4, n_faults: 1, width: 150.0, height: 150.0, cell_size: 3.0, n_tasks: 50, max_tasks: 50, max_time: 900.0, map_seed: 1004}
  - {n_robots: 4, n_faults: 2, width: 150.0, height: 150.0, cell_size: 3.0, n_tasks: 50, max_tasks: 50, max_time: 900.0, map_seed: 1004}
  - {n_robots: 5, n_faults: 1, width: 150.0, height: 150.0, cell_size: 3.0, n_tasks: 50, max_tasks: 50, max_time: 900.0, map_seed: 1004}
  - {n_robots: 5, n_faults: 2, width: 150.0, height: 150.0, cell_size: 3.0, n_tasks: 50, max_tasks: 50, max_time: 900.0, map_seed: 1004}
seeds: [300, 301, 302, 303, 304, 305, 306, 307, 308, 309, 310, 311, 312, 313, 314]
policies:
  - mtsp_backtrack
  - mtsp_epistemic
  - mcts
  - {name: mcts, params: {delta: 0.0}, label: mcts-d0}
