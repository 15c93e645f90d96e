"""Dataset generation (transitions D1/D2/test, trajectories D3/TM-test) and their Parquet tables."""
