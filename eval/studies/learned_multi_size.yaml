name: learned_multi_size
description: one macro actor for every team size (max_robots=8), cloned from del on multi_task N = 3, 5, 8, vs the scripted planners, held-out maps
scenario: multi_task
# The padded layout (issue 14 item 2): every team size <= 8 shares the observation and
# action spaces, so one checkpoint plays all three cells. Scripted planners play the
# same episodes padded or not (tests/envs/test_max_robots.py).
overrides: {max_robots: 8}
grid:
  n_robots: [3, 5, 8]
# Held-out maps: imitation trained on seeds 100000.. (recorded in the checkpoint), and
# these were not looked at while building it.
seeds: [31000, 31001, 31002, 31003, 31004, 31005, 31006, 31007, 31008, 31009,
        31010, 31011, 31012, 31013, 31014, 31015, 31016, 31017, 31018, 31019,
        31020, 31021, 31022, 31023, 31024, 31025, 31026, 31027, 31028, 31029,
        31030, 31031, 31032, 31033, 31034, 31035, 31036, 31037, 31038, 31039,
        31040, 31041, 31042, 31043, 31044, 31045, 31046, 31047, 31048, 31049]
policies:
  - {name: learned, label: bc_multi_size, params: {checkpoint: ../../docs/results/multi_task_bc/bc.pt}}
  - {name: learned, label: dagger_multi_size, params: {checkpoint: ../../docs/results/multi_task_dagger/bc.pt}}
  - {name: learned, label: dagger6_multi_size, params: {checkpoint: ../../docs/results/multi_task_dagger6/bc.pt}}
  - del
  - greedy_frontier
