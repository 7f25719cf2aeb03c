name: mtsp
description: >-
  Time-boxed run of eval/studies/mtsp.yaml: both 30x30 settings (all 14 cells) and
  90x90 at N=3 (1 and 2 faults) only, episode seeds 100-104 (never used while developing).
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
  - {n_robots: 3, n_faults: 1, width: 90.0, height: 90.0, cell_size: 2.0, n_tasks: 30, max_tasks: 30, max_time: 600.0, map_seed: 1003}
  - {n_robots: 3, n_faults: 2, width: 90.0, height: 90.0, cell_size: 2.0, n_tasks: 30, max_tasks: 30, max_time: 600.0, map_seed: 1003}
seeds: [100, 101, 102, 103, 104]
policies: [mtsp_backtrack, mtsp_epistemic, mcts]
