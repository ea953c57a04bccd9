"""The wheel holds every package of the project: a subpackage left out of pyproject.toml's list
installs a toolkit that fails at its first import (controller.modes once did)."""
from __future__ import annotations

import tomllib
from fnmatch import fnmatchcase

from interface.config import REPO_ROOT


def test_every_package_of_the_tree_goes_into_the_wheel():
    find = tomllib.loads((REPO_ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]["packages"]["find"]
    in_tree = {".".join(init.parent.relative_to(REPO_ROOT).parts) for init in REPO_ROOT.rglob("__init__.py")
               if not {"tests", "build", ".venv", "docs", "benchmarks"} & set(init.relative_to(REPO_ROOT).parts)}
    # setuptools' find matches each package name against the include patterns, as fnmatch does
    shipped = {name for name in in_tree if any(fnmatchcase(name, pattern) for pattern in find["include"])}
    assert in_tree - shipped == set()
    assert {"cosim.master", "controller.modes", "vehicles", "scenarios"} <= shipped
    assert not any(name.startswith("tests") for name in shipped)
