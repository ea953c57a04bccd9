"""Every pinned dependency is installed at its pin and imports: a missing or broken one fails the
suite instead of turning the tests that need it into skips."""
from __future__ import annotations

import importlib
import re
import tomllib
from importlib import metadata

import pytest

from interface.config import REPO_ROOT

PROJECT = tomllib.loads((REPO_ROOT / "pyproject.toml").read_text())["project"]
PINS = dict(re.fullmatch(r"([A-Za-z0-9_.-]+)==(\S+)", pin).groups()
            for pin in PROJECT["dependencies"] + PROJECT["optional-dependencies"]["test"])
# distribution -> the module it is imported as, where the names differ
MODULES = {"tomli-w": "tomli_w", "pytest": "pytest", "libcosimpy": "libcosimpy.CosimExecution"}


def test_every_dependency_is_pinned_exactly():
    assert PINS and len(PINS) == len(PROJECT["dependencies"]) + len(PROJECT["optional-dependencies"]["test"])


@pytest.mark.parametrize("distribution", sorted(PINS))
def test_each_pinned_dependency_is_installed_at_its_pin_and_imports(distribution):
    assert metadata.version(distribution) == PINS[distribution]
    importlib.import_module(MODULES.get(distribution, distribution))


def test_the_exudyn_build_the_plant_uses_loads():
    from plant.exudyn_build import BUILD, exu
    assert BUILD and exu.__version__ == PINS["exudyn"]
