# Artifact paths of the pipeline, defined once: the vars of dvc.yaml and pipelines/*/dvc.yaml.
paths:
  d1: data/transitions/d1
  d2: data/transitions/d2
  fmim_test: data/transitions/test
  # Per scene family F (params `families`): D3, TM test and unscreened sets at <root>/F.
  d3: data/d3
  tm_test: data/tm_test
  unscreened: data/unscreened  # evaluation sets, no planner screening
  paper_family: midpoint  # the paper's box rule: Table 1's FM diagnosis and the timing table
  fm: data/models/fm
  im: data/models/im
  contact: data/models/contact  # the contact head (self-supervised, on D3's queries)
  distance: data/models/distance  # the distance head `collision_head: distance` weighs
  distance_family: anywhere  # the family whose D3 queries the distance head is fitted on
  tm: data/tm
  eval: data/eval
  metrics: reports/metrics
  runtime: reports/runtime  # run-time figures (seconds, rates); no stage depends on them
  plots: reports/plots
  figures: reports/figures
  tables: reports/tables
  reference: reports/reference

