# The `tm_rectify` stage of the neuroplan pipeline, one item per variant; in its own file so
# that DVC rewrites a small dvc.lock beside it after each item (docs/DECISIONS.md, "One lock
# file per per-variant stage"). Paths as in ../../dvc.yaml.
vars:
  - ../paths.yaml
  - ../../params.yaml:variants

stages:
  tm_rectify:
    foreach: ${variants}
    do:
      wdir: ../..  # paths below are relative to the repository root
      cmd: python stages/train_tm.py --phase rectify --variant ${key} --d3 ${paths.d3}/${item.family}
        --tm-test ${paths.tm_test}/${item.family} --fm ${paths.fm} --im ${paths.im} --distance ${paths.distance}
        --init ${paths.tm}/${key}/priors
        --out ${paths.tm}/${key}/final --history ${paths.plots}/tm/${key}_rectify.csv
      deps:
        - neuroplan/artifacts.py
        - neuroplan/codec.py
        - neuroplan/config.py
        - neuroplan/data/__init__.py
        - neuroplan/data/schema.py
        - neuroplan/data/tables.py
        - neuroplan/errors.py
        - neuroplan/evaluation/__init__.py
        - neuroplan/evaluation/geometric.py
        - neuroplan/evaluation/polyline.py
        - neuroplan/models/__init__.py
        - neuroplan/models/checkpoint.py
        - neuroplan/models/contact.py
        - neuroplan/models/distance.py
        - neuroplan/models/fm.py
        - neuroplan/models/im.py
        - neuroplan/models/kinematics.py
        - neuroplan/models/losses.py
        - neuroplan/models/normalization.py
        - neuroplan/models/tm.py
        - neuroplan/models/tm_inference.py
        - neuroplan/names.py
        - neuroplan/pipeline/__init__.py
        - neuroplan/pipeline/context.py
        - neuroplan/pipeline/entry.py
        - neuroplan/pipeline/history.py
        - neuroplan/pipeline/model_stages.py
        - neuroplan/pipeline/tm_stages.py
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
        - neuroplan/training/fm_im.py
        - neuroplan/training/loop.py
        - neuroplan/training/priors.py
        - neuroplan/training/query_box.py
        - neuroplan/training/rectification.py
        - neuroplan/training/tm.py
        - neuroplan/training/tm_objectives.py
        - stages/train_tm.py
        - ${paths.tm}/${key}/priors
        - ${paths.fm}
        - ${paths.im}
        - ${paths.distance}  # weighed by `collision_head: distance` (DVC has no per-item deps)
        - ${paths.d3}/${item.family}
        - ${paths.tm_test}/${item.family}
      params:
        - tm
        - scene
        - variants.${key}
      outs:
        - ${paths.tm}/${key}/final
      plots:
        - ${paths.plots}/tm/${key}_rectify.csv:
            cache: false
            persist: true
            x: epoch
            y: tm_rectify_loss
