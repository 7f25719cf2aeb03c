name: learned_multi_size_keep_best
description: fresh held-out check of conv DAgger-4 actors trained with --keep-best (early stopping per round), without and with --weight-decay 0.01, beside the shipped conv DAgger-4 actor and del, on multi_task N = 3, 5, 8 (max_robots=8)
scenario: multi_task
overrides: {max_robots: 8}
grid:
  n_robots: [3, 5, 8]
# Held-out maps 49000-49099, fresh: chosen before the keep-best runs were trained and
# played once, after both were final (the actors trained on seeds 100000-103299,
# recorded in their checkpoints, checked by the harness).
seeds: [49000, 49001, 49002, 49003, 49004, 49005, 49006, 49007, 49008, 49009,
        49010, 49011, 49012, 49013, 49014, 49015, 49016, 49017, 49018, 49019,
        49020, 49021, 49022, 49023, 49024, 49025, 49026, 49027, 49028, 49029,
        49030, 49031, 49032, 49033, 49034, 49035, 49036, 49037, 49038, 49039,
        49040, 49041, 49042, 49043, 49044, 49045, 49046, 49047, 49048, 49049,
        49050, 49051, 49052, 49053, 49054, 49055, 49056, 49057, 49058, 49059,
        49060, 49061, 49062, 49063, 49064, 49065, 49066, 49067, 49068, 49069,
        49070, 49071, 49072, 49073, 49074, 49075, 49076, 49077, 49078, 49079,
        49080, 49081, 49082, 49083, 49084, 49085, 49086, 49087, 49088, 49089,
        49090, 49091, 49092, 49093, 49094, 49095, 49096, 49097, 49098, 49099]
policies:
  - {name: learned, label: conv_keep_best, params: {checkpoint: ../../docs/results/multi_task_conv_keep_best/bc.pt}}
  - {name: learned, label: conv_keep_best_wd, params: {checkpoint: ../../docs/results/multi_task_conv_keep_best_wd/bc.pt}}
  - {name: learned, label: conv_dagger4, params: {checkpoint: ../../docs/results/multi_task_conv_dagger4/bc.pt}}
  - del
