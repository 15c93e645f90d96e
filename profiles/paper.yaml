# Paper profile: the counts and model sizes of the paper / SPEC §4-6 (hours on CPU; see README).
data:
  shard_transitions: 5000
  shard_trajectories: 50
  d1_transitions: 500000
  d2_transitions: 500000
  test_transitions: 30000
  d3_trajectories: 12000
  tm_test_trajectories: 4000
fm:
  trunk: [512]
  head_hidden: 128
  train: {epochs: 100, batch_size: 512, patience: 10}
im:
  hidden: [1024, 1024, 1024, 1024]
  train: {epochs: 100, batch_size: 512, patience: 10}
tm:
  d_shared: 256
  lr: 0.0001
  batch_size: 64
  eval_queries: 4000
variants:
  TM1: {n_gru: 1, d_gru: 256, rectify_epochs: 200}
  TM2: {n_gru: 2, d_gru: 768, rectify_epochs: 200}
  TM3: {n_gru: 2, d_gru: 768, prior_epochs: 50, rectify_epochs: 150}
  TM4: {n_gru: 2, d_gru: 768, supervised_epochs: 50, rectify_epochs: 150}
  TM5: {n_gru: 2, d_gru: 768, supervised_epochs: 200}
  TM6: {n_gru: 1, d_gru: 256, rectify_epochs: 200, w_col: 1.0, collision_head: distance}
  TM5A: {n_gru: 2, d_gru: 768, supervised_epochs: 200, family: anywhere}
  TM6A: {n_gru: 1, d_gru: 256, rectify_epochs: 200, w_col: 1.0, collision_head: distance,
         family: anywhere}
eval:
  episodes: 200
  timing_queries: 200
