"""Parameter files: TOML in, validated plain dicts out, every error naming its file and key."""
from __future__ import annotations

import copy
import math
import tomllib
from collections.abc import Mapping
from pathlib import Path
from typing import Any

# The source checkout. Only the repository's own test bench is found from here (the reference
# trajectories under results/reference/); data files are package data (interface/resources.py).
REPO_ROOT = Path(__file__).resolve().parents[1]


class ConfigError(ValueError):
    """A parameter file is broken: says which file, which key and what was expected."""

    def __init__(self, source: str | Path, key: str | None, problem: str):
        self.source, self.key, self.problem = str(source), key, problem
        where = f"{self.source}: {key}: " if key else f"{self.source}: "
        super().__init__(where + problem)


def load_toml(path: str | Path) -> dict[str, Any]:
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ConfigError(path, None, "file not found") from None
    except (OSError, UnicodeDecodeError) as e:
        raise ConfigError(path, None, f"cannot be read: {e}") from None
    return parse_toml(text, path)


def parse_toml(text: str, source: str | Path) -> dict[str, Any]:
    """TOML text (a file's content, or a parameter holding one) as a dict."""
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise ConfigError(source, None, f"not valid TOML: {e}") from None


def merge_overrides(defaults: Mapping[str, Any], overrides: Mapping[str, Any],
                    source: str | Path, prefix: str = "") -> dict[str, Any]:
    """`defaults` with `overrides` applied; every overriding key must exist in `defaults`
    and keep its kind (number, string, bool, table)."""
    merged = copy.deepcopy(dict(defaults))
    for key, value in overrides.items():
        dotted = f"{prefix}{key}"
        if key not in defaults:
            known = ", ".join(sorted(defaults)) or "none"
            raise ConfigError(source, dotted, f"unknown key (known here: {known})")
        base = defaults[key]
        if isinstance(base, Mapping):
            if not isinstance(value, Mapping):
                raise ConfigError(source, dotted, "expected a table")
            merged[key] = merge_overrides(base, value, source, dotted + ".")
        else:
            merged[key] = coerce_like(base, value, source, dotted)
    return merged


def coerce_like(template: Any, value: Any, source: str | Path, key: str) -> Any:
    """`value` checked against the kind of `template`; an int is accepted where a float is."""
    if isinstance(template, bool):
        if not isinstance(value, bool):
            raise ConfigError(source, key, f"expected true or false, got {value!r}")
        return value
    if isinstance(template, (int, float)):
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(source, key, f"expected a number, got {value!r}")
        if not math.isfinite(value):
            raise ConfigError(source, key, f"expected a finite number, got {value!r}")
        if isinstance(template, int) and not isinstance(value, int):
            raise ConfigError(source, key, f"expected an integer, got {value!r}")
        return float(value) if isinstance(template, float) else value
    if isinstance(template, str):
        if not isinstance(value, str):
            raise ConfigError(source, key, f"expected a string, got {value!r}")
        return value
    if isinstance(template, list):
        if not isinstance(value, list):
            raise ConfigError(source, key, f"expected a list, got {value!r}")
        return value
    raise ConfigError(source, key, f"cannot override a value of kind {type(template).__name__}")


def check_range(value: float, low: float | None, high: float | None, source: str | Path, key: str) -> None:
    if (low is not None and value < low) or (high is not None and value > high):
        span = f"[{low if low is not None else '-inf'}, {high if high is not None else 'inf'}]"
        raise ConfigError(source, key, f"{value!r} is out of range {span}")


def require(table: Mapping[str, Any], key: str, source: str | Path, prefix: str = "") -> Any:
    if key not in table:
        raise ConfigError(source, prefix + key, "missing required key")
    return table[key]
