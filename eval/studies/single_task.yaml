name: single_task
description: Ch. 4.6.1 (L1185) one task needing k robots, DEL vs flock vs ideal
scenario: single_task
# The task needs 2-3 robots; a team of 2 needs both.
cells:
  - {n_robots: 2, required_robots: [2, 2]}
  - {n_robots: 3}
  - {n_robots: 5}
  - {n_robots: 8}
seeds: 15
policies: [del, flock, ideal]
