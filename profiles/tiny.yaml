# Tiny profile: every stage in a few minutes on 2 cores; used by the tests. Only overrides are listed.
data:
  shard_transitions: 200
  shard_trajectories: 4
  d1_transitions: 400
  d1_steps_per_setup: 5
  d2_transitions: 400
  test_transitions: 150
  d3_trajectories: 12
  tm_test_trajectories: 8
planner:
  shortcut_iterations: 20
fm:
  trunk: [64]
  head_hidden: 32
  train: {epochs: 3, batch_size: 64}
im:
  hidden: [64, 64]
  train: {epochs: 3, batch_size: 64}
tm:
  d_shared: 32
  batch_size: 4
  eval_every: 2
  eval_queries: 8
variants:
  TM1: {n_gru: 1, d_gru: 16, rectify_epochs: 2}
  TM2: {n_gru: 2, d_gru: 32, rectify_epochs: 2}
  TM3: {n_gru: 2, d_gru: 32, prior_epochs: 1, rectify_epochs: 1, rectify_prior_scale: 1.0}
  TM4: {n_gru: 2, d_gru: 32, supervised_epochs: 1, rectify_epochs: 1}
  TM5: {n_gru: 2, d_gru: 32, supervised_epochs: 2}
  TM6: {n_gru: 1, d_gru: 16, rectify_epochs: 2, w_col: 1.0, collision_head: distance}
  TM5A: {n_gru: 1, d_gru: 16, supervised_epochs: 1, family: anywhere, obstacle_input: line}
  TM6A: null  # the defaults' TM6A is not trained on this profile (variants merge key by key)
eval:
  episodes: 2
  unscreened: 4
  timing_queries: 3
  batch_size: 8
