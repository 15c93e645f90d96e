"""Reporting: the paper's reference numbers, side-by-side tables and the ``reports/README.md`` page.

Submodules: :mod:`.reference` (paper Tables 1/2 loaders), :mod:`.tables` (Markdown/CSV/LaTeX
renderers), :mod:`.report` (:func:`~neuroplan.reporting.report.write_report`). Import them directly;
this package imports nothing so that ``import neuroplan.reporting`` stays free of pandas.
"""
