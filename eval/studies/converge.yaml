name: converge
description: >-
  Ch. 6.4 (L1781-L1800): no communication, 30x30 m, 1 m/s, at most 100 iterations, range
  noise N(0, 0.5) / bearing noise N(0, 0.1), sensors drawn per robot and episode.
  Experiment 1 (Fig. 6.6): everyone meets at one goal, 2-5 robots x 3-5 goals.
  Experiment 2 (Fig. 6.8): every robot at its own goal, goals = robots, 2-5 robots.
  50 trials per cell on fresh episode seeds 1000-1049 (the policies were developed on 0-19).
env_id: epizoo/converge-v0
scenario: rendezvous
cells:
  - {mission: rendezvous, n_robots: 2, n_goals: 3}
  - {mission: rendezvous, n_robots: 2, n_goals: 4}
  - {mission: rendezvous, n_robots: 2, n_goals: 5}
  - {mission: rendezvous, n_robots: 3, n_goals: 3}
  - {mission: rendezvous, n_robots: 3, n_goals: 4}
  - {mission: rendezvous, n_robots: 3, n_goals: 5}
  - {mission: rendezvous, n_robots: 4, n_goals: 3}
  - {mission: rendezvous, n_robots: 4, n_goals: 4}
  - {mission: rendezvous, n_robots: 4, n_goals: 5}
  - {mission: rendezvous, n_robots: 5, n_goals: 3}
  - {mission: rendezvous, n_robots: 5, n_goals: 4}
  - {mission: rendezvous, n_robots: 5, n_goals: 5}
  - {mission: distinct, n_robots: 2, n_goals: 2}
  - {mission: distinct, n_robots: 3, n_goals: 3}
  - {mission: distinct, n_robots: 4, n_goals: 4}
  - {mission: distinct, n_robots: 5, n_goals: 5}
seeds: [1000, 1001, 1002, 1003, 1004, 1005, 1006, 1007, 1008, 1009,
        1010, 1011, 1012, 1013, 1014, 1015, 1016, 1017, 1018, 1019,
        1020, 1021, 1022, 1023, 1024, 1025, 1026, 1027, 1028, 1029,
        1030, 1031, 1032, 1033, 1034, 1035, 1036, 1037, 1038, 1039,
        1040, 1041, 1042, 1043, 1044, 1045, 1046, 1047, 1048, 1049]
policies: [aif_higher, aif_first, nearest_goal]
