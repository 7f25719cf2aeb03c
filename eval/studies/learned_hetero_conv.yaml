name: learned_hetero_conv
description: fresh held-out check of conv DAgger-3 actors on hetero N = 4 with 1 fault (issue 14), without and with --class-weight-power 0.5 and with per-kind heads (conv_kinds), beside the shipped MLP DAgger-3 actor and del
scenario: hetero
overrides: {n_faults: 1}
# Held-out maps 51000-51099, fresh: chosen before the three conv runs were trained, played
# once after all three were final (the actors trained on seeds 100000-101899, recorded in
# their checkpoints, checked by the harness).
seeds: [51000, 51001, 51002, 51003, 51004, 51005, 51006, 51007, 51008, 51009,
        51010, 51011, 51012, 51013, 51014, 51015, 51016, 51017, 51018, 51019,
        51020, 51021, 51022, 51023, 51024, 51025, 51026, 51027, 51028, 51029,
        51030, 51031, 51032, 51033, 51034, 51035, 51036, 51037, 51038, 51039,
        51040, 51041, 51042, 51043, 51044, 51045, 51046, 51047, 51048, 51049,
        51050, 51051, 51052, 51053, 51054, 51055, 51056, 51057, 51058, 51059,
        51060, 51061, 51062, 51063, 51064, 51065, 51066, 51067, 51068, 51069,
        51070, 51071, 51072, 51073, 51074, 51075, 51076, 51077, 51078, 51079,
        51080, 51081, 51082, 51083, 51084, 51085, 51086, 51087, 51088, 51089,
        51090, 51091, 51092, 51093, 51094, 51095, 51096, 51097, 51098, 51099]
policies:
  - {name: learned, label: conv_dagger3, params: {checkpoint: ../../docs/results/hetero_conv_dagger3/bc.pt}}
  - {name: learned, label: conv_cw_dagger3, params: {checkpoint: ../../docs/results/hetero_conv_cw_dagger3/bc.pt}}
  - {name: learned, label: conv_kinds_dagger3, params: {checkpoint: ../../docs/results/hetero_conv_kinds_dagger3/bc.pt}}
  - {name: learned, label: mlp_dagger3, params: {checkpoint: ../../docs/results/hetero_dagger/bc.pt}}
  - del
