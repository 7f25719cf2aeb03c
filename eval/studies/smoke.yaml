name: smoke
description: a one-minute check of the harness (multi_task, 2-3 robots, 2 maps)
scenario: multi_task
grid:
  n_robots: [2, 3]
seeds: 2
policies: [del, flock, ideal, greedy_frontier]
