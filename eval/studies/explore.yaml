name: explore
description: Ch. 2.5 (L597) unknown maps, one task, heuristic vs rendezvous-only vs connected
scenario: explore
grid:
  n_robots: [3, 5, 8]
seeds: 15
policies: [heuristic, rendezvous, flock]
