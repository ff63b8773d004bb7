"""Shared test configuration: the ``slow`` marker (Dask clusters, compaction runs, YADE
runs, the few tests over 10 s) and the session fixtures that several modules share.

``make test`` runs everything; ``make test-fast`` deselects ``-m slow``. Packings the
helpers of :mod:`tests.lattices` make are shared too (built once per session, each caller
gets its own copy).
"""

import pytest

from micromacro.studies import parse_study, run_study

from .studies_helpers import TINY


def pytest_collection_modifyitems(config, items):
    """The tests that run YADE (``yade``, 14–20 s each) are ``slow`` too (issue 27.5)."""
    for item in items:
        if item.get_closest_marker("yade") is not None:
            item.add_marker(pytest.mark.slow)


@pytest.fixture(scope="session", name="full_sync")
def full_sync_fixture(tmp_path_factory):
    """The tiny study run uninterrupted on the synchronous scheduler (test_studies,
    test_studies_runs; read only)."""
    out = tmp_path_factory.mktemp("full")
    spec = parse_study(TINY, source="tiny.toml")
    df = run_study(spec, out, scheduler="synchronous", quiet=True)
    return out, df
