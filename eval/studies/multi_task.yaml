name: multi_task
description: Ch. 4.6.2 (L1218) an unknown number of tasks, sum of requirements <= N
scenario: multi_task
grid:
  n_robots: [2, 3, 5, 8]
seeds: 15
policies: [del, flock, ideal]
