name: converge_learned
description: >-
  The learned row of the converge study: a MAPPO checkpoint (train/mappo.py --env converge-v0,
  rendezvous, 3 robots, 3 goals; docs/results/converge_learned/README) against the three
  scripted policies on the converge study's fresh episode seeds 1000-1049, in the one cell it
  was trained for (its actor's input size fixes N and |G|).
env_id: epizoo/converge-v0
scenario: rendezvous
cells:
  - {mission: rendezvous, n_robots: 3, n_goals: 3}
seeds: [1000, 1001, 1002, 1003, 1004, 1005, 1006, 1007, 1008, 1009,
        1010, 1011, 1012, 1013, 1014, 1015, 1016, 1017, 1018, 1019,
        1020, 1021, 1022, 1023, 1024, 1025, 1026, 1027, 1028, 1029,
        1030, 1031, 1032, 1033, 1034, 1035, 1036, 1037, 1038, 1039,
        1040, 1041, 1042, 1043, 1044, 1045, 1046, 1047, 1048, 1049]
policies:
  - {name: learned_converge, params: {checkpoint: ../../docs/results/converge_learned/final.pt}}
