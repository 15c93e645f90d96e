"""Evaluation: FM/IM test table, geometric metrics, simulator execution."""
