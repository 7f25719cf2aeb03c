name: learned_multi_size_conv
description: the map-CNN actor (arch conv) against the flat MLP, both cloned from del by the same DAgger recipe on multi_task N = 3, 5, 8 (max_robots=8), on fresh held-out maps
scenario: multi_task
overrides: {max_robots: 8}
grid:
  n_robots: [3, 5, 8]
# Held-out maps 47000-47049, fresh for this comparison (not looked at while building): the
# actors trained on seeds 100000.. (recorded in their checkpoints, checked by the harness).
seeds: [47000, 47001, 47002, 47003, 47004, 47005, 47006, 47007, 47008, 47009,
        47010, 47011, 47012, 47013, 47014, 47015, 47016, 47017, 47018, 47019,
        47020, 47021, 47022, 47023, 47024, 47025, 47026, 47027, 47028, 47029,
        47030, 47031, 47032, 47033, 47034, 47035, 47036, 47037, 47038, 47039,
        47040, 47041, 47042, 47043, 47044, 47045, 47046, 47047, 47048, 47049]
policies:
  - {name: learned, label: conv_dagger3, params: {checkpoint: ../../docs/results/multi_task_conv_dagger3/bc.pt}}
  - {name: learned, label: conv_dagger4, params: {checkpoint: ../../docs/results/multi_task_conv_dagger4/bc.pt}}
  - {name: learned, label: conv_dagger5, params: {checkpoint: ../../docs/results/multi_task_conv_dagger5/bc.pt}}
  - {name: learned, label: mlp_dagger3, params: {checkpoint: ../../docs/results/multi_task_mlp_dagger3/bc.pt}}
  - {name: learned, label: mlp_dagger6_old, params: {checkpoint: ../../docs/results/multi_task_dagger6/bc.pt}}
  - del
