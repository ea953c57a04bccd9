"""Where the project's files are, in a source checkout and in an installed package alike: the
data (vehicles, controller settings, scenarios, sweeps) ships as package data and is found with
importlib.resources, never from the location of the code that reads it."""
from __future__ import annotations

import hashlib
from collections.abc import Callable, Iterable
from importlib import resources
from pathlib import Path

from .config import ConfigError

DATA_PACKAGES = ("vehicles", "controllers", "scenarios", "sweeps")


def package_dir(package: str) -> Path:
    """The folder of an importable package of the project (code or data)."""
    return Path(str(resources.files(package)))


def data_file(package: str, name: str) -> Path:
    """A file of one of the DATA_PACKAGES, e.g. data_file("vehicles", "reference.toml")."""
    return package_dir(package) / name


def scenario_path(scenario: str | Path) -> Path:
    """A scenario file: a path as given, or, when no such file exists, a bundled scenario by name
    (`standard_course` or `standard_course.toml`)."""
    path = Path(scenario)
    if path.exists() or len(path.parts) > 1:
        return path
    bundled = data_file("scenarios", path.name if path.suffix == ".toml" else f"{path.name}.toml")
    if bundled.is_file():
        return bundled
    known = ", ".join(sorted(p.stem for p in package_dir("scenarios").glob("*.toml")))
    raise ConfigError(scenario, None, f"no such file, and no bundled scenario of that name (bundled: {known})")


def files_digest(paths: Iterable[Path], salt: str = "", keep: Callable[[Path], bool] = lambda path: True) -> str:
    """SHA-256 over `salt` and the names (from each path's parent) and contents of the files under
    `paths` that `keep` accepts, in a fixed order; caches are never part of it."""
    sha = hashlib.sha256(salt.encode())
    for root in paths:
        files = [root] if root.is_file() else sorted(
            f for f in root.rglob("*") if f.is_file() and "__pycache__" not in f.parts and keep(f))
        for f in files:
            sha.update(str(f.relative_to(root.parent)).encode() + b"\0" + f.read_bytes())
    return sha.hexdigest()


DEFAULT_VEHICLE = data_file("vehicles", "reference.toml")
