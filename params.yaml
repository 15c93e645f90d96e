# neuroplan params, profile 'default' (written by `neuroplan profile default`)
profile: default
scene:
  time_step: 0.004166666666666667
  gravity: -9.81
  action_repeat: 3
  dq_max: 0.0625
  motor_force: 500.0
  max_velocity: 10.0
  position_gain: 0.7
  velocity_gain: 1.0
  magnet_radius: 0.05
  tool_radius: 0.03
  tool_length: 0.06
  cube_size: 0.05
  obstacle_size:
  - 0.1
  - 0.3
  - 0.2
  obstacle_drop: 0.07
  obstacle_jitter: 0.05
  obstacle_placement: midpoint
  goal_radius:
  - 0.45
  - 0.75
  goal_azimuth: 1.2
  start_ee_height:
  - 0.35
  - 0.75
  clearance: 0.02
data:
  seed: 20260101
  workers: 0
  shard_transitions: 2000
  shard_trajectories: 25
  d1_transitions: 60000
  d1_steps_per_setup: 10
  d2_transitions: 60000
  test_transitions: 6000
  obstacle_fraction: 0.9
  colliding_fraction: 0.8
  magnet_fraction: 0.1
  d3_trajectories: 1200
  tm_test_trajectories: 400
  max_states: 52
planner:
  range: 0.5
  goal_bias: 0.1
  edge_resolution: 0.01
  max_iterations: 3000
  timeout: 10.0
  shortcut_iterations: 60
  candidates: 1
  checker: pybullet
  margin: 0.14
fm:
  trunk:
  - 512
  head_hidden: 128
  activation: tanh
  head_weights: {}
  cube_gate: true
  collision_weight: 1.0
  train:
    lr: 0.001
    weight_decay: 0.0001
    batch_size: 256
    epochs: 30
    grad_clip: 2.0
    val_fraction: 0.1
    patience: 8
    seed: 0
im:
  hidden:
  - 512
  - 512
  - 512
  activation: tanh
  dtheta_weight: 7.0
  dmgt_weight: 1.0
  train:
    lr: 0.001
    weight_decay: 0.0001
    batch_size: 256
    epochs: 30
    grad_clip: 2.0
    val_fraction: 0.1
    patience: 8
    seed: 0
tm:
  n_timesteps: 50
  d_shared: 128
  w_init: 0.5
  w_goal: 3.0
  w_ef: 5.0
  stop_gradient: true
  keep_best: true
  lr: 0.001
  weight_decay: 0.0001
  batch_size: 64
  grad_clip: 2.0
  eval_every: 10
  eval_queries: 200
  val_fraction: 0.1
  obstacle_input: quat
  output: residual
  seed: 0
  priors:
    spacing: 1.0
    step_cap: 1.0
    angle: 1.0
    length: 1.0
    backtrack: 1.0
    step_cap_m: 0.05
variants:
  TM1:
    n_gru: 1
    d_gru: 64
    supervised_epochs: 0
    prior_epochs: 0
    rectify_epochs: 80
    rectify_prior_scale: 0.0
    w_col: 0.0
    family: midpoint
    obstacle_input: tm
  TM2:
    n_gru: 2
    d_gru: 256
    supervised_epochs: 0
    prior_epochs: 0
    rectify_epochs: 80
    rectify_prior_scale: 0.0
    w_col: 0.0
    family: midpoint
    obstacle_input: tm
  TM3:
    n_gru: 2
    d_gru: 256
    supervised_epochs: 0
    prior_epochs: 20
    rectify_epochs: 60
    rectify_prior_scale: 0.0
    w_col: 0.0
    family: midpoint
    obstacle_input: tm
  TM4:
    n_gru: 2
    d_gru: 256
    supervised_epochs: 20
    prior_epochs: 0
    rectify_epochs: 60
    rectify_prior_scale: 0.0
    w_col: 0.0
    family: midpoint
    obstacle_input: tm
  TM5:
    n_gru: 2
    d_gru: 256
    supervised_epochs: 80
    prior_epochs: 0
    rectify_epochs: 0
    rectify_prior_scale: 0.0
    w_col: 0.0
    family: midpoint
    obstacle_input: tm
  TM6:
    n_gru: 1
    d_gru: 64
    supervised_epochs: 0
    prior_epochs: 0
    rectify_epochs: 160
    rectify_prior_scale: 0.0
    w_col: 1.0
    family: midpoint
    obstacle_input: tm
    collision_head: distance
  TM5A:
    n_gru: 2
    d_gru: 256
    supervised_epochs: 80
    prior_epochs: 0
    rectify_epochs: 0
    rectify_prior_scale: 0.0
    w_col: 0.0
    family: anywhere
    obstacle_input: line
  TM6A:
    n_gru: 1
    d_gru: 64
    supervised_epochs: 0
    prior_epochs: 0
    rectify_epochs: 160
    rectify_prior_scale: 0.0
    w_col: 1.0
    family: anywhere
    obstacle_input: tm
    collision_head: distance
families:
- midpoint
- anywhere
eval:
  episodes: 200
  max_repeats: 20
  tol_cfg: 0.02
  tol_ee: 0.03
  ik_tol: 0.02
  timing_queries: 50
  batch_size: 200
  seed: 7
  hybrid_budget: 1.0
  unscreened: 100
tracking:
  experiment: neuroplan
  enabled: true
