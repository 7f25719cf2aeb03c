name: coverage
description: Ch. 3.8 (L837) coverage with up to 7 tasks and 0/1/2 faults, DEL vs connected vs ideal
scenario: coverage
grid:
  n_robots: [2, 3, 5, 8]
  n_faults: [0, 1, 2]
seeds: 15
policies: [del, flock, ideal]
