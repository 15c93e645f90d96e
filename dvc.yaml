# neuroplan pipeline. Artifact paths are defined once (pipelines/paths.yaml) and passed to the stages;
# the per-variant stages live in pipelines/<stage>/dvc.yaml, each with its own dvc.lock.
# Uncached outputs (cache: false) are persist: true: DVC deletes other outputs before it runs a
# stage, and a failing stage (say, an unreachable tracking store) would otherwise lose them for good.
# Params are listed per key that the stage reads, so an unrelated change reruns nothing.
vars:
  - pipelines/paths.yaml  # artifact paths, shared with pipelines/*/dvc.yaml

stages:
  transitions:
    cmd: python stages/transitions.py --d1 ${paths.d1} --d2 ${paths.d2} --test ${paths.fmim_test}
      --metrics ${paths.metrics}/transitions.json --runtime ${paths.runtime}/transitions.json
    deps:
      - neuroplan/artifacts.py
      - neuroplan/codec.py
      - neuroplan/config.py
      - neuroplan/data/__init__.py
      - neuroplan/data/schema.py
      - neuroplan/data/shards.py
      - neuroplan/data/tables.py
      - neuroplan/data/trajectories.py
      - neuroplan/data/transitions.py
      - neuroplan/errors.py
      - neuroplan/pipeline/__init__.py
      - neuroplan/pipeline/code_deps.py
      - neuroplan/pipeline/context.py
      - neuroplan/pipeline/data_stages.py
      - neuroplan/pipeline/entry.py
      - neuroplan/planning/__init__.py
      - neuroplan/planning/interpolation.py
      - neuroplan/planning/rrt.py
      - neuroplan/planning/smoothing.py
      - neuroplan/seeding.py
      - neuroplan/sim/__init__.py
      - neuroplan/sim/collision_check.py
      - neuroplan/sim/geometry.py
      - neuroplan/sim/iiwa_geometry.py
      - neuroplan/sim/queries.py
      - neuroplan/sim/render.py
      - neuroplan/sim/sampling.py
      - neuroplan/sim/scene.py
      - neuroplan/sim/sphere_bounds.py
      - neuroplan/sim/sphere_kernels.py
      - neuroplan/sim/world.py
      - neuroplan/sim/wrist.py
      - stages/transitions.py
    params:
      - scene
      - data.seed
      - data.shard_transitions
      - data.d1_transitions
      - data.d1_steps_per_setup
      - data.d2_transitions
      - data.test_transitions
      - data.obstacle_fraction
      - data.colliding_fraction
      - data.magnet_fraction
    outs:
      - ${paths.d1}:
          persist: true
      - ${paths.d2}:
          persist: true
      - ${paths.fmim_test}:
          persist: true
    metrics:
      - ${paths.metrics}/transitions.json:
          cache: false
          persist: true
      - ${paths.runtime}/transitions.json:
          cache: false
          persist: true

  trajectories:
    foreach: ${families}
    do:
      cmd: python stages/trajectories.py --family ${item} --d3 ${paths.d3}/${item}
        --tm-test ${paths.tm_test}/${item} --metrics ${paths.metrics}/trajectories/${item}.json
        --runtime ${paths.runtime}/trajectories/${item}.json
      deps:
        - neuroplan/artifacts.py
        - neuroplan/codec.py
        - neuroplan/config.py
        - neuroplan/data/__init__.py
        - neuroplan/data/schema.py
        - neuroplan/data/shards.py
        - neuroplan/data/tables.py
        - neuroplan/data/trajectories.py
        - neuroplan/data/transitions.py
        - neuroplan/errors.py
        - neuroplan/pipeline/__init__.py
        - neuroplan/pipeline/code_deps.py
        - neuroplan/pipeline/context.py
        - neuroplan/pipeline/data_stages.py
        - neuroplan/pipeline/entry.py
        - neuroplan/planning/__init__.py
        - neuroplan/planning/interpolation.py
        - neuroplan/planning/rrt.py
        - neuroplan/planning/smoothing.py
        - neuroplan/seeding.py
        - neuroplan/sim/__init__.py
        - neuroplan/sim/collision_check.py
        - neuroplan/sim/geometry.py
        - neuroplan/sim/iiwa_geometry.py
        - neuroplan/sim/queries.py
        - neuroplan/sim/render.py
        - neuroplan/sim/sampling.py
        - neuroplan/sim/scene.py
        - neuroplan/sim/sphere_bounds.py
        - neuroplan/sim/sphere_kernels.py
        - neuroplan/sim/world.py
        - neuroplan/sim/wrist.py
        - stages/trajectories.py
      params:
        - scene
        - data.seed
        - data.shard_trajectories
        - data.d3_trajectories
        - data.tm_test_trajectories
        - data.obstacle_fraction
        - data.max_states
        - planner
      outs:
        - ${paths.d3}/${item}:
            persist: true
        - ${paths.tm_test}/${item}:
            persist: true
      metrics:
        - ${paths.metrics}/trajectories/${item}.json:
            cache: false
            persist: true
        - ${paths.runtime}/trajectories/${item}.json:
            cache: false
            persist: true

  train_fm:
    cmd: python stages/train_model.py --kind fm --data ${paths.d1} --out ${paths.fm}
      --metrics ${paths.metrics}/fm.json --history ${paths.plots}/fm_history.csv
      --runtime ${paths.runtime}/fm.json
    deps:
      - neuroplan/artifacts.py
      - neuroplan/codec.py
      - neuroplan/config.py
      - neuroplan/data/__init__.py
      - neuroplan/data/schema.py
      - neuroplan/data/tables.py
      - neuroplan/errors.py
      - neuroplan/models/__init__.py
      - neuroplan/models/checkpoint.py
      - neuroplan/models/fm.py
      - neuroplan/models/im.py
      - neuroplan/models/losses.py
      - neuroplan/models/normalization.py
      - neuroplan/names.py
      - neuroplan/pipeline/__init__.py
      - neuroplan/pipeline/context.py
      - neuroplan/pipeline/entry.py
      - neuroplan/pipeline/history.py
      - neuroplan/pipeline/model_stages.py
      - neuroplan/training/__init__.py
      - neuroplan/training/fm_im.py
      - neuroplan/training/loop.py
      - stages/train_model.py
      - ${paths.d1}
    params:
      - fm
    outs:
      - ${paths.fm}
    metrics:
      - ${paths.metrics}/fm.json:
          cache: false
          persist: true
      - ${paths.runtime}/fm.json:
          cache: false
          persist: true
    plots:
      - ${paths.plots}/fm_history.csv:
          cache: false
          persist: true
          x: epoch
          y: val_loss

  train_im:
    cmd: python stages/train_model.py --kind im --data ${paths.d2} --out ${paths.im}
      --metrics ${paths.metrics}/im.json --history ${paths.plots}/im_history.csv
      --runtime ${paths.runtime}/im.json
    deps:
      - neuroplan/artifacts.py
      - neuroplan/codec.py
      - neuroplan/config.py
      - neuroplan/data/__init__.py
      - neuroplan/data/schema.py
      - neuroplan/data/tables.py
      - neuroplan/errors.py
      - neuroplan/models/__init__.py
      - neuroplan/models/checkpoint.py
      - neuroplan/models/fm.py
      - neuroplan/models/im.py
      - neuroplan/models/losses.py
      - neuroplan/models/normalization.py
      - neuroplan/names.py
      - neuroplan/pipeline/__init__.py
      - neuroplan/pipeline/context.py
      - neuroplan/pipeline/entry.py
      - neuroplan/pipeline/history.py
      - neuroplan/pipeline/model_stages.py
      - neuroplan/training/__init__.py
      - neuroplan/training/fm_im.py
      - neuroplan/training/loop.py
      - stages/train_model.py
      - ${paths.d2}
    params:
      - im
    outs:
      - ${paths.im}
    metrics:
      - ${paths.metrics}/im.json:
          cache: false
          persist: true
      - ${paths.runtime}/im.json:
          cache: false
          persist: true
    plots:
      - ${paths.plots}/im_history.csv:
          cache: false
          persist: true
          x: epoch
          y: val_loss

  evaluate_fm_im:
    cmd: python stages/evaluate_fm_im.py --fm ${paths.fm} --im ${paths.im} --test ${paths.fmim_test}
      --out reports/fm_im --reference ${paths.reference} --metrics ${paths.metrics}/fm_im.json
    deps:
      - neuroplan/artifacts.py
      - neuroplan/codec.py
      - neuroplan/config.py
      - neuroplan/data/__init__.py
      - neuroplan/data/schema.py
      - neuroplan/data/tables.py
      - neuroplan/errors.py
      - neuroplan/evaluation/__init__.py
      - neuroplan/evaluation/fm_im.py
      - neuroplan/models/__init__.py
      - neuroplan/models/checkpoint.py
      - neuroplan/models/fm.py
      - neuroplan/models/im.py
      - neuroplan/models/losses.py
      - neuroplan/models/normalization.py
      - neuroplan/names.py
      - neuroplan/pipeline/__init__.py
      - neuroplan/pipeline/context.py
      - neuroplan/pipeline/entry.py
      - neuroplan/pipeline/fm_im_eval_stage.py
      - neuroplan/reporting/__init__.py
      - neuroplan/reporting/reference.py
      - neuroplan/reporting/tables.py
      - stages/evaluate_fm_im.py
      - ${paths.fm}
      - ${paths.im}
      - ${paths.fmim_test}
      - ${paths.reference}/table1_fm_im.csv
    outs:
      - reports/fm_im/table.md:
          cache: false
          persist: true
      - reports/fm_im/table.csv:
          cache: false
          persist: true
      - reports/fm_im/table.tex:
          cache: false
          persist: true
    metrics:
      - ${paths.metrics}/fm_im.json:
          cache: false
          persist: true

  train_contact:
    cmd: python stages/train_contact.py --d3 ${paths.d3}/${paths.paper_family} --out ${paths.contact}
      --metrics ${paths.metrics}/contact.json
    deps:
      - neuroplan/artifacts.py
      - neuroplan/codec.py
      - neuroplan/config.py
      - neuroplan/data/__init__.py
      - neuroplan/data/schema.py
      - neuroplan/data/tables.py
      - neuroplan/errors.py
      - neuroplan/models/__init__.py
      - neuroplan/models/checkpoint.py
      - neuroplan/models/contact.py
      - neuroplan/models/fm.py
      - neuroplan/models/im.py
      - neuroplan/models/kinematics.py
      - neuroplan/models/losses.py
      - neuroplan/models/normalization.py
      - neuroplan/names.py
      - neuroplan/pipeline/__init__.py
      - neuroplan/pipeline/contact_stage.py
      - neuroplan/pipeline/context.py
      - neuroplan/pipeline/entry.py
      - neuroplan/pipeline/history.py
      - neuroplan/pipeline/model_stages.py
      - neuroplan/seeding.py
      - neuroplan/sim/__init__.py
      - neuroplan/sim/collision_check.py
      - neuroplan/sim/geometry.py
      - neuroplan/sim/iiwa_geometry.py
      - neuroplan/sim/queries.py
      - neuroplan/sim/render.py
      - neuroplan/sim/sampling.py
      - neuroplan/sim/scene.py
      - neuroplan/sim/sphere_bounds.py
      - neuroplan/sim/sphere_kernels.py
      - neuroplan/sim/world.py
      - neuroplan/sim/wrist.py
      - neuroplan/training/__init__.py
      - neuroplan/training/contact.py
      - neuroplan/training/fm_im.py
      - neuroplan/training/loop.py
      - stages/train_contact.py
      - ${paths.d3}/${paths.paper_family}
    params:
      - scene
      - data.seed
    outs:
      - ${paths.contact}
    metrics:
      - ${paths.metrics}/contact.json:
          cache: false
          persist: true

  train_distance:
    cmd: python stages/train_distance.py --d3 ${paths.d3}/${paths.distance_family} --out ${paths.distance}
      --metrics ${paths.metrics}/distance.json
    deps:
      - neuroplan/artifacts.py
      - neuroplan/codec.py
      - neuroplan/config.py
      - neuroplan/data/__init__.py
      - neuroplan/data/schema.py
      - neuroplan/data/tables.py
      - neuroplan/errors.py
      - neuroplan/models/__init__.py
      - neuroplan/models/checkpoint.py
      - neuroplan/models/contact.py
      - neuroplan/models/distance.py
      - neuroplan/models/fm.py
      - neuroplan/models/im.py
      - neuroplan/models/kinematics.py
      - neuroplan/models/losses.py
      - neuroplan/models/normalization.py
      - neuroplan/names.py
      - neuroplan/pipeline/__init__.py
      - neuroplan/pipeline/context.py
      - neuroplan/pipeline/distance_head.py
      - neuroplan/pipeline/entry.py
      - neuroplan/pipeline/history.py
      - neuroplan/pipeline/model_stages.py
      - neuroplan/seeding.py
      - neuroplan/sim/__init__.py
      - neuroplan/sim/collision_check.py
      - neuroplan/sim/geometry.py
      - neuroplan/sim/iiwa_geometry.py
      - neuroplan/sim/queries.py
      - neuroplan/sim/render.py
      - neuroplan/sim/sampling.py
      - neuroplan/sim/scene.py
      - neuroplan/sim/sphere_bounds.py
      - neuroplan/sim/sphere_kernels.py
      - neuroplan/sim/world.py
      - neuroplan/sim/wrist.py
      - neuroplan/training/__init__.py
      - neuroplan/training/contact.py
      - neuroplan/training/distance.py
      - neuroplan/training/fm_im.py
      - neuroplan/training/loop.py
      - stages/train_distance.py
      - ${paths.d3}/${paths.distance_family}
    params:
      - scene
      - data.seed
    outs:
      - ${paths.distance}
    metrics:
      - ${paths.metrics}/distance.json:
          cache: false
          persist: true

  diagnose_fm:
    cmd: python stages/diagnose_fm.py --fm ${paths.fm} --im ${paths.im} --contact ${paths.contact}
      --test ${paths.fmim_test}
      --tm-test ${paths.tm_test}/${paths.paper_family} --metrics ${paths.metrics}/fm_signal.json
    deps:
      - neuroplan/artifacts.py
      - neuroplan/codec.py
      - neuroplan/config.py
      - neuroplan/data/__init__.py
      - neuroplan/data/schema.py
      - neuroplan/data/tables.py
      - neuroplan/errors.py
      - neuroplan/evaluation/__init__.py
      - neuroplan/evaluation/execution.py
      - neuroplan/evaluation/fm_signal.py
      - neuroplan/models/__init__.py
      - neuroplan/models/checkpoint.py
      - neuroplan/models/contact.py
      - neuroplan/models/fm.py
      - neuroplan/models/im.py
      - neuroplan/models/kinematics.py
      - neuroplan/models/losses.py
      - neuroplan/models/normalization.py
      - neuroplan/models/tm.py
      - neuroplan/names.py
      - neuroplan/pipeline/__init__.py
      - neuroplan/pipeline/context.py
      - neuroplan/pipeline/entry.py
      - neuroplan/pipeline/fm_signal_stage.py
      - neuroplan/planning/__init__.py
      - neuroplan/planning/interpolation.py
      - neuroplan/planning/rrt.py
      - neuroplan/planning/smoothing.py
      - neuroplan/seeding.py
      - neuroplan/sim/__init__.py
      - neuroplan/sim/collision_check.py
      - neuroplan/sim/geometry.py
      - neuroplan/sim/iiwa_geometry.py
      - neuroplan/sim/queries.py
      - neuroplan/sim/render.py
      - neuroplan/sim/sampling.py
      - neuroplan/sim/scene.py
      - neuroplan/sim/sphere_bounds.py
      - neuroplan/sim/sphere_kernels.py
      - neuroplan/sim/world.py
      - neuroplan/sim/wrist.py
      - neuroplan/training/__init__.py
      - neuroplan/training/contact.py
      - neuroplan/training/fm_im.py
      - neuroplan/training/joint_keeping.py
      - neuroplan/training/loop.py
      - neuroplan/training/rectification.py
      - stages/diagnose_fm.py
      - ${paths.fm}
      - ${paths.im}
      - ${paths.contact}
      - ${paths.fmim_test}
      - ${paths.tm_test}/${paths.paper_family}
    params:
      - scene
      - eval.episodes
      - eval.max_repeats
      - eval.tol_cfg
      - tm.n_timesteps
    metrics:
      - ${paths.metrics}/fm_signal.json:
          cache: false
          persist: true

  evaluate_baselines:
    foreach: ${families}
    do:
      cmd: python stages/evaluate_baselines.py --tm-test ${paths.tm_test}/${item}
        --out ${paths.eval}/baselines/${item} --metrics ${paths.metrics}/eval/baselines/${item}.json
      deps:
        - neuroplan/artifacts.py
        - neuroplan/codec.py
        - neuroplan/config.py
        - neuroplan/data/__init__.py
        - neuroplan/data/schema.py
        - neuroplan/data/tables.py
        - neuroplan/data/trajectories.py
        - neuroplan/errors.py
        - neuroplan/evaluation/__init__.py
        - neuroplan/evaluation/episodes.py
        - neuroplan/evaluation/execution.py
        - neuroplan/evaluation/geometric.py
        - neuroplan/evaluation/polyline.py
        - neuroplan/evaluation/sim_metrics.py
        - neuroplan/models/__init__.py
        - neuroplan/models/checkpoint.py
        - neuroplan/models/fm.py
        - neuroplan/models/im.py
        - neuroplan/models/losses.py
        - neuroplan/models/normalization.py
        - neuroplan/models/tm.py
        - neuroplan/models/tm_inference.py
        - neuroplan/names.py
        - neuroplan/pipeline/__init__.py
        - neuroplan/pipeline/context.py
        - neuroplan/pipeline/entry.py
        - neuroplan/pipeline/eval_stages.py
        - neuroplan/planner/__init__.py
        - neuroplan/planner/api.py
        - neuroplan/planner/checker.py
        - neuroplan/planner/densify.py
        - neuroplan/planner/pacing.py
        - neuroplan/planner/self_check.py
        - neuroplan/planning/__init__.py
        - neuroplan/planning/hybrid.py
        - neuroplan/planning/interpolation.py
        - neuroplan/planning/rrt.py
        - neuroplan/planning/smoothing.py
        - neuroplan/reporting/__init__.py
        - neuroplan/reporting/trajectory_figures.py
        - neuroplan/seeding.py
        - neuroplan/sim/__init__.py
        - neuroplan/sim/collision_check.py
        - neuroplan/sim/geometry.py
        - neuroplan/sim/iiwa_geometry.py
        - neuroplan/sim/queries.py
        - neuroplan/sim/render.py
        - neuroplan/sim/sampling.py
        - neuroplan/sim/scene.py
        - neuroplan/sim/sphere_bounds.py
        - neuroplan/sim/sphere_kernels.py
        - neuroplan/sim/world.py
        - neuroplan/sim/wrist.py
        - stages/evaluate_baselines.py
        - ${paths.tm_test}/${item}
      params:
        - scene
        - planner
        - eval.episodes
        - eval.seed
        - eval.max_repeats
        - eval.tol_cfg
        - eval.tol_ee
        - eval.ik_tol
      outs:
        - ${paths.eval}/baselines/${item}
      metrics:
        - ${paths.metrics}/eval/baselines/${item}.json:
            cache: false
            persist: true

  unscreened:
    foreach: ${families}
    do:
      cmd: python stages/unscreened.py --family ${item} --out ${paths.unscreened}/${item}
      deps:
        - neuroplan/artifacts.py
        - neuroplan/codec.py
        - neuroplan/config.py
        - neuroplan/data/__init__.py
        - neuroplan/data/schema.py
        - neuroplan/data/shards.py
        - neuroplan/data/tables.py
        - neuroplan/errors.py
        - neuroplan/evaluation/__init__.py
        - neuroplan/evaluation/unscreened.py
        - neuroplan/pipeline/__init__.py
        - neuroplan/pipeline/context.py
        - neuroplan/pipeline/entry.py
        - neuroplan/pipeline/unscreened_data.py
        - neuroplan/seeding.py
        - neuroplan/sim/__init__.py
        - neuroplan/sim/collision_check.py
        - neuroplan/sim/geometry.py
        - neuroplan/sim/iiwa_geometry.py
        - neuroplan/sim/queries.py
        - neuroplan/sim/render.py
        - neuroplan/sim/sampling.py
        - neuroplan/sim/scene.py
        - neuroplan/sim/sphere_bounds.py
        - neuroplan/sim/sphere_kernels.py
        - neuroplan/sim/world.py
        - neuroplan/sim/wrist.py
        - stages/unscreened.py
      params:
        - scene
        - data.seed
        - eval.unscreened
      outs:
        - ${paths.unscreened}/${item}:
            persist: true

  evaluate_unscreened:
    cmd: python stages/evaluate_unscreened.py --tm ${paths.tm} --unscreened ${paths.unscreened}/${paths.paper_family}
      --out ${paths.eval}/unscreened --metrics ${paths.metrics}/eval/unscreened.json
    deps:
      - neuroplan/artifacts.py
      - neuroplan/codec.py
      - neuroplan/config.py
      - neuroplan/data/__init__.py
      - neuroplan/data/schema.py
      - neuroplan/data/tables.py
      - neuroplan/data/trajectories.py
      - neuroplan/errors.py
      - neuroplan/evaluation/__init__.py
      - neuroplan/evaluation/episodes.py
      - neuroplan/evaluation/execution.py
      - neuroplan/evaluation/geometric.py
      - neuroplan/evaluation/polyline.py
      - neuroplan/evaluation/sim_metrics.py
      - neuroplan/evaluation/timing.py
      - neuroplan/models/__init__.py
      - neuroplan/models/checkpoint.py
      - neuroplan/models/fm.py
      - neuroplan/models/im.py
      - neuroplan/models/losses.py
      - neuroplan/models/normalization.py
      - neuroplan/models/tm.py
      - neuroplan/models/tm_inference.py
      - neuroplan/names.py
      - neuroplan/pipeline/__init__.py
      - neuroplan/pipeline/context.py
      - neuroplan/pipeline/entry.py
      - neuroplan/pipeline/eval_stages.py
      - neuroplan/pipeline/unscreened_stage.py
      - neuroplan/planner/__init__.py
      - neuroplan/planner/api.py
      - neuroplan/planner/checker.py
      - neuroplan/planner/densify.py
      - neuroplan/planner/pacing.py
      - neuroplan/planner/self_check.py
      - neuroplan/planning/__init__.py
      - neuroplan/planning/hybrid.py
      - neuroplan/planning/interpolation.py
      - neuroplan/planning/rrt.py
      - neuroplan/planning/smoothing.py
      - neuroplan/reporting/__init__.py
      - neuroplan/reporting/trajectory_figures.py
      - neuroplan/seeding.py
      - neuroplan/sim/__init__.py
      - neuroplan/sim/collision_check.py
      - neuroplan/sim/geometry.py
      - neuroplan/sim/iiwa_geometry.py
      - neuroplan/sim/queries.py
      - neuroplan/sim/render.py
      - neuroplan/sim/sampling.py
      - neuroplan/sim/scene.py
      - neuroplan/sim/sphere_bounds.py
      - neuroplan/sim/sphere_kernels.py
      - neuroplan/sim/world.py
      - neuroplan/sim/wrist.py
      - stages/evaluate_unscreened.py
      - ${paths.tm}
      - ${paths.unscreened}/${paths.paper_family}
    params:
      - scene
      - planner
      - eval.seed
      - eval.max_repeats
      - eval.tol_cfg
      - eval.tol_ee
      - eval.ik_tol
      - eval.hybrid_budget
      - variants  # which TMs it evaluates (a removed variant's folder stays on disk)
    outs:
      - ${paths.eval}/unscreened
    metrics:
      - ${paths.metrics}/eval/unscreened.json:
          cache: false
          persist: true

  timing:
    cmd: python stages/timing.py --tm ${paths.tm} --tm-test ${paths.tm_test}/${paths.paper_family} --out ${paths.metrics}/timing.csv
    deps:
      - neuroplan/artifacts.py
      - neuroplan/codec.py
      - neuroplan/config.py
      - neuroplan/data/__init__.py
      - neuroplan/data/schema.py
      - neuroplan/data/tables.py
      - neuroplan/data/trajectories.py
      - neuroplan/errors.py
      - neuroplan/evaluation/__init__.py
      - neuroplan/evaluation/timing.py
      - neuroplan/models/__init__.py
      - neuroplan/models/checkpoint.py
      - neuroplan/models/fm.py
      - neuroplan/models/im.py
      - neuroplan/models/losses.py
      - neuroplan/models/normalization.py
      - neuroplan/models/tm.py
      - neuroplan/models/tm_inference.py
      - neuroplan/names.py
      - neuroplan/pipeline/__init__.py
      - neuroplan/pipeline/context.py
      - neuroplan/pipeline/entry.py
      - neuroplan/pipeline/timing_stage.py
      - neuroplan/planner/__init__.py
      - neuroplan/planner/api.py
      - neuroplan/planner/checker.py
      - neuroplan/planner/densify.py
      - neuroplan/planner/pacing.py
      - neuroplan/planner/self_check.py
      - neuroplan/planning/__init__.py
      - neuroplan/planning/hybrid.py
      - neuroplan/planning/interpolation.py
      - neuroplan/planning/rrt.py
      - neuroplan/planning/smoothing.py
      - neuroplan/seeding.py
      - neuroplan/sim/__init__.py
      - neuroplan/sim/collision_check.py
      - neuroplan/sim/geometry.py
      - neuroplan/sim/iiwa_geometry.py
      - neuroplan/sim/queries.py
      - neuroplan/sim/render.py
      - neuroplan/sim/sampling.py
      - neuroplan/sim/scene.py
      - neuroplan/sim/sphere_bounds.py
      - neuroplan/sim/sphere_kernels.py
      - neuroplan/sim/world.py
      - neuroplan/sim/wrist.py
      - stages/timing.py
      - ${paths.tm}
      - ${paths.tm_test}/${paths.paper_family}
    params:
      - scene
      - planner
      - eval.timing_queries
      - eval.batch_size
      - eval.seed
      - eval.hybrid_budget
      - variants  # the variants it times come from params, not from the folders on disk
    outs:
      - ${paths.metrics}/timing.csv:
          cache: false
          persist: true

  report:
    cmd: python stages/report.py --metrics ${paths.metrics}
      --reference ${paths.reference} --figures ${paths.figures} --out reports
    deps:
      - neuroplan/artifacts.py
      - neuroplan/codec.py
      - neuroplan/config.py
      - neuroplan/errors.py
      - neuroplan/evaluation/__init__.py
      - neuroplan/evaluation/obstacle_input.py
      - neuroplan/evaluation/seeds.py
      - neuroplan/names.py
      - neuroplan/pipeline/__init__.py
      - neuroplan/pipeline/context.py
      - neuroplan/pipeline/entry.py
      - neuroplan/pipeline/report_stage.py
      - neuroplan/reporting/__init__.py
      - neuroplan/reporting/ablation_merge.py
      - neuroplan/reporting/ablation_pose.py
      - neuroplan/reporting/ablations.py
      - neuroplan/reporting/fm_signal.py
      - neuroplan/reporting/obstacle_input.py
      - neuroplan/reporting/reference.py
      - neuroplan/reporting/report.py
      - neuroplan/reporting/tables.py
      - stages/report.py
      - ${paths.metrics}
      - ${paths.reference}
    params:
      - profile
      - eval.episodes
      - variants  # the rows it reports (a removed variant's metrics stay on disk)
    outs:
      - reports/README.md:
          cache: false
          persist: true
      - ${paths.tables}:
          cache: false
          persist: true
