# Your trajectory-model variants. `neuroplan profile NAME` (and `make repro PROFILE=NAME`) merges this
# file over the profile's variants, key by key, and writes the result to params.yaml; no command
# writes this file. Each entry: a new variant, or fields that override a profile's variant; a missing
# field takes its default (neuroplan/config.py, VariantConfig); `NAME: null` drops that variant.
# For example:
#   TM7: {n_gru: 1, d_gru: 128, prior_epochs: 5, rectify_epochs: 20}
