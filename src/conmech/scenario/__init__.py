"""Scenario files: a run described in TOML instead of Python (``conmech run FILE.toml``).

:mod:`conmech.scenario.schema` holds the schema, the loader and the overrides;
:mod:`conmech.scenario.build` turns a scenario into the model, chart, reference, controller,
plant and sensor and runs it. Every built-in example ships as a scenario file
(:func:`builtin_names`, :func:`builtin`; ``conmech show NAME`` prints one to copy).
"""

from __future__ import annotations

import tomllib
from functools import lru_cache
from importlib import resources

from .schema import (
    EXAMPLE_KEYS,
    SCHEMA,
    Key,
    Scenario,
    ScenarioError,
    dump_toml,
    from_settings,
    load,
    loads,
    parse_override,
    schema_markdown,
    shipped_keys,
)

__all__ = ["Key", "SCHEMA", "Scenario", "ScenarioError", "load", "loads", "parse_override", "schema_markdown",
           "builtin", "builtin_names", "builtin_sweep_names", "builtin_text", "resolve", "dump_toml", "from_settings"]


def _files():
    return resources.files("conmech.scenario") / "files"


@lru_cache(maxsize=1)
def builtin_names() -> tuple[str, ...]:
    """The shipped scenario files (one per built-in example), by name."""
    names = sorted(p.name[:-5] for p in _files().iterdir() if p.name.endswith(".toml"))
    for n in names:
        data = tomllib.loads(builtin_text(n))
        if "example" in data:
            EXAMPLE_KEYS[data["example"]] = shipped_keys(data)
    return tuple(names)


@lru_cache(maxsize=1)
def builtin_sweep_names() -> tuple[str, ...]:
    """The shipped sweep files (scenarios with a ``[sweep]`` section: ``conmech sweep NAME``), by name."""
    return tuple(sorted(p.name[:-5] for p in (_files() / "sweeps").iterdir() if p.name.endswith(".toml")))


def builtin_text(name: str) -> str:
    """The text of shipped scenario or sweep ``name`` (what ``conmech show NAME`` prints)."""
    for p in (_files() / f"{name}.toml", _files() / "sweeps" / f"{name}.toml"):
        if p.is_file():
            return p.read_text()
    raise KeyError(f"no built-in scenario {name!r}; known: {', '.join(builtin_names() + builtin_sweep_names())}")


def builtin(name: str, overrides=()) -> Scenario:
    """Shipped scenario ``name`` (validated), with ``key=value`` overrides."""
    text = builtin_text(name)
    data = tomllib.loads(text)
    allowed = shipped_keys(data)
    return loads(text, source=f"builtin:{name}", base_dir=None, overrides=overrides, allowed=allowed)


def resolve(name_or_path: str, overrides=()) -> Scenario:
    """A scenario from a shipped name (``ellipse``) or a file path (``my_task.toml``)."""
    if name_or_path.endswith(".toml"):
        return load(name_or_path, overrides)
    if name_or_path in builtin_names() or name_or_path in builtin_sweep_names():
        return builtin(name_or_path, overrides)
    raise KeyError(f"unknown example {name_or_path!r}; known: {', '.join(builtin_names() + builtin_sweep_names())} "
                   f"(or give a .toml file)")
