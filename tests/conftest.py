"""Shared test configuration: the ``slow`` marker (Dask clusters, compaction runs, YADE
runs, the few tests over 10 s).

``make test`` runs everything; ``make test-fast`` deselects ``-m slow``.
"""

import pytest


def pytest_collection_modifyitems(config, items):
    """The tests that run YADE (``yade``, 14–20 s each) are ``slow`` too (issue 27.5)."""
    for item in items:
        if item.get_closest_marker("yade") is not None:
            item.add_marker(pytest.mark.slow)
