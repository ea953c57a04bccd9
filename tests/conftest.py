"""Fixtures shared by the test modules: the small test FMUs and the project's FMUs, each built
once per session (and reused across sessions while their sources are unchanged)."""
from __future__ import annotations

import pytest

from fmu.build import build_fmus
from fmus.catalog import build_test_fmus


@pytest.fixture(scope="session")
def fmus(request):
    return build_test_fmus(request.config.cache.mkdir("test-fmus"))


class _BuiltOnDemand(dict):
    """name -> FMU path, each built (or reused) the first time it is asked for."""

    def __init__(self, out_dir):
        super().__init__()
        self.out_dir = out_dir

    def __missing__(self, name):
        self[name] = build_fmus(self.out_dir, [name])[name]
        return self[name]


@pytest.fixture(scope="session")
def project_fmus(request):
    return _BuiltOnDemand(request.config.cache.mkdir("project-fmus"))
