name: hetero
description: Ch. 4.6.3 (L1240) UAV + UGV teams, 0/1/2 faults, DEL+GA vs flock vs ideal (Table 4.1)
scenario: hetero
grid:
  n_robots: [2, 3, 5, 8]
  n_faults: [0, 1, 2]
seeds: 15
policies: [del, flock, ideal]
