"""Shared test configuration: the ``slow`` marker (Dask clusters, compaction runs).

``make test`` runs everything; ``make test-fast`` deselects ``-m slow``.
"""
