"""The findings checklist rows beyond the paper are decided from Table 2 (obstacle, Cfg)."""

from __future__ import annotations

import pandas as pd

from neuroplan.reporting.report import _beyond_claims


def _t2(values: dict[tuple[str, str], float]) -> pd.DataFrame:
    rows = [
        {"model": m, "mode": "cfg", "setup": "obstacle", "metric": k, "value": v}
        for (m, k), v in values.items()
    ]
    return pd.DataFrame(rows)


def test_beyond_the_paper_claims() -> None:
    t2 = _t2({("TM1", "m"): 60, ("TM1", "c"): 30, ("TM5", "m"): 85, ("TM5", "c"): 10,
              ("TM6", "m"): 70, ("TM6", "c"): 20, ("interpolation", "m"): 25})  # fmt: skip
    assert [ok for _, ok in _beyond_claims(t2)] == [True, True, True]
    t2 = _t2({("TM1", "m"): 40, ("TM1", "c"): 30, ("TM5", "m"): 75, ("TM5", "c"): 10,
              ("TM6", "m"): 50, ("TM6", "c"): 35, ("interpolation", "m"): 25})  # fmt: skip
    assert [ok for _, ok in _beyond_claims(t2)] == [False, False, False]
    assert [ok for _, ok in _beyond_claims(_t2({("TM1", "m"): 40}))] == [None, None, None]
