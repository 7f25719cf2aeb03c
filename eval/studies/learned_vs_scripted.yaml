name: learned_vs_scripted
description: learned macro policies (torchrl MAPPO, SB3 PPO, MaskablePPO) vs scripted ones on the laptop preset, held-out maps
scenario: laptop
# Held-out maps: training resets draw 63-bit seeds from seeded streams (train/mappo.py,
# train/sb3_ppo.py), never these small ones.
seeds: [10000, 10001, 10002, 10003, 10004, 10005, 10006, 10007, 10008, 10009,
        10010, 10011, 10012, 10013, 10014, 10015, 10016, 10017, 10018, 10019,
        10020, 10021, 10022, 10023, 10024, 10025, 10026, 10027, 10028, 10029,
        10030, 10031, 10032, 10033, 10034, 10035, 10036, 10037, 10038, 10039,
        10040, 10041, 10042, 10043, 10044, 10045, 10046, 10047, 10048, 10049]
# Model paths are relative to this file's folder; the models live in the repository
# (docs/results/), not in an installed package.
policies:
  - {name: learned, label: mappo, params: {checkpoint: ../../docs/results/laptop/final.pt}}
  - {name: sb3, label: sb3_ppo, params: {path: ../../docs/results/laptop_sb3/model.zip}}
  - {name: sb3_maskable, label: sb3_maskable,
     params: {path: ../../docs/results/laptop_maskable/model.zip}}
  - del
  - heuristic
  - greedy_frontier
  - random
