name: learned_multi_size_conv_check
description: fresh held-out checks of the conv DAgger-4 and DAgger-5 actors on multi_task N = 3, 5, 8 (max_robots=8), beside the 6-round MLP and del
scenario: multi_task
overrides: {max_robots: 8}
grid:
  n_robots: [3, 5, 8]
# Held-out maps 48000-48099, fresh: 48000-48049 played once after the 4-round conv
# actor was final, 48050-48099 once after the 5-round one (the
# actors trained on seeds 100000.., recorded in their checkpoints, checked by the harness).
seeds: [48000, 48001, 48002, 48003, 48004, 48005, 48006, 48007, 48008, 48009,
        48010, 48011, 48012, 48013, 48014, 48015, 48016, 48017, 48018, 48019,
        48020, 48021, 48022, 48023, 48024, 48025, 48026, 48027, 48028, 48029,
        48030, 48031, 48032, 48033, 48034, 48035, 48036, 48037, 48038, 48039,
        48040, 48041, 48042, 48043, 48044, 48045, 48046, 48047, 48048, 48049,
        48050, 48051, 48052, 48053, 48054, 48055, 48056, 48057, 48058, 48059,
        48060, 48061, 48062, 48063, 48064, 48065, 48066, 48067, 48068, 48069,
        48070, 48071, 48072, 48073, 48074, 48075, 48076, 48077, 48078, 48079,
        48080, 48081, 48082, 48083, 48084, 48085, 48086, 48087, 48088, 48089,
        48090, 48091, 48092, 48093, 48094, 48095, 48096, 48097, 48098, 48099]
policies:
  - {name: learned, label: conv_dagger4, params: {checkpoint: ../../docs/results/multi_task_conv_dagger4/bc.pt}}
  - {name: learned, label: conv_dagger5, params: {checkpoint: ../../docs/results/multi_task_conv_dagger5/bc.pt}}
  - {name: learned, label: mlp_dagger6_old, params: {checkpoint: ../../docs/results/multi_task_dagger6/bc.pt}}
  - del
