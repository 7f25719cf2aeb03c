name: explore
description: Ch. 2.5 (L597) unknown maps, one task, heuristic vs rendezvous-only vs connected
scenario: explore
grid:
  n_robots: [3, 5, 8]
# Fresh maps, never used while developing the planners (those were seeds < 5000).
seeds: [5000, 5001, 5002, 5003, 5004, 5005, 5006, 5007, 5008, 5009, 5010, 5011, 5012, 5013,
        5014]
policies: [heuristic, rendezvous, flock]
