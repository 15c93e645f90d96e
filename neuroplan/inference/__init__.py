"""Planning with trained trajectory models: the query / plan Parquet interface and batch planning.

It sits above ``models`` (TM inference) and ``sim`` (goal IK, FK of the plans); the classical
planners it may combine with live below it, in :mod:`neuroplan.planning`.
"""
