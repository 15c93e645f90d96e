# The `evaluate_tm` stage of the neuroplan pipeline, one item per variant; in its own file so
# that DVC rewrites a small dvc.lock beside it after each item (docs/DECISIONS.md, "One lock
# file per per-variant stage"). Paths as in ../../dvc.yaml.
vars:
  - ../paths.yaml
  - ../../params.yaml:variants

stages:
  evaluate_tm:
    foreach: ${variants}
    do:
      wdir: ../..  # paths below are relative to the repository root
      cmd: python stages/evaluate_tm.py --variant ${key} --model ${paths.tm}/${key}/final
        --tm-test ${paths.tm_test}/${item.family} --out ${paths.eval}/${key} --metrics ${paths.metrics}/eval/${key}.json
        --figure ${paths.figures}/trajectories_${key}.png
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
        - stages/evaluate_tm.py
        - ${paths.tm}/${key}/final
        - ${paths.tm_test}/${item.family}
      params:
        - scene
        - planner
        - eval.episodes
        - eval.seed
        - eval.max_repeats
        - eval.tol_cfg
        - eval.tol_ee
        - eval.ik_tol
        - eval.hybrid_budget
      outs:
        - ${paths.eval}/${key}
        - ${paths.figures}/trajectories_${key}.png:
            cache: false
            persist: true
      metrics:
        - ${paths.metrics}/eval/${key}.json:
            cache: false
            persist: true
