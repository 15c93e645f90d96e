"""Stage-level functions: each reads its inputs, calls the library, writes outputs, metrics and
``meta.json``, and logs one MLflow run. ``stages/*.py`` are thin wrappers around these."""
