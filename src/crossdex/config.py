"""Strict YAML -> dataclass loading: unknown keys and wrong shapes are errors, never ignored."""

from __future__ import annotations

import copy
import dataclasses
import numbers
import types
import typing
from pathlib import Path
from typing import Any, TypeVar

import yaml

from crossdex.errors import ConfigError
from crossdex.paths import CFG_DIR

T = TypeVar("T")


_FIRST_READ: dict[Path, Any] = {}


def read_yaml(path: Path) -> dict[str, Any]:
    """Read a YAML mapping; a missing file or a non-mapping document raises :class:`ConfigError`.

    The project's own defaults (files under ``cfg/``) are read once per process and then served from memory, so a
    long run keeps the defaults of the code it imported: a ``cfg/env.yaml`` that gains a key while a teacher trains
    does not break that teacher's final evaluation."""
    key = Path(path).resolve()
    if key in _FIRST_READ:
        return copy.deepcopy(_FIRST_READ[key])
    data = _parse_yaml(Path(path))  # errors name the path as the caller gave it
    if CFG_DIR.resolve() in key.parents:
        _FIRST_READ[key] = copy.deepcopy(data)
    return data


def _parse_yaml(path: Path) -> dict[str, Any]:
    if not path.is_file():
        raise ConfigError(f"config file {path} not found")
    try:
        data = yaml.safe_load(path.read_text())
    except yaml.YAMLError as exc:
        raise ConfigError(f"config file {path} is not valid YAML: {str(exc).splitlines()[0]}") from exc
    if not isinstance(data, dict):
        raise ConfigError(f"config file {path} must hold a mapping, got {type(data).__name__}")
    return data


def check_choice(name: str, value: object, valid: typing.Sequence[str]) -> None:
    """A one-line :class:`ConfigError` unless ``value`` is one of ``valid``: "<name> <value> is not one of ..."."""
    if value not in valid:
        raise ConfigError(f"{name} {value!r} is not one of {', '.join(valid)}")


def _convert(tp: Any, value: Any, where: str) -> Any:
    origin = typing.get_origin(tp)
    if dataclasses.is_dataclass(tp) and isinstance(value, dict):
        return from_dict(tp, value, where)
    if origin in (list, tuple) and isinstance(value, (list, tuple)):
        args = typing.get_args(tp)
        inner = args[0] if args else Any
        items = [_convert(inner, v, f"{where}[{i}]") for i, v in enumerate(value)]
        return tuple(items) if origin is tuple else items
    if origin in (typing.Union, types.UnionType):
        if value is None:
            return None
        for arg in typing.get_args(tp):
            if arg is not type(None):
                return _convert(arg, value, where)
    if tp is float and isinstance(value, int) and not isinstance(value, bool):
        return float(value)
    check_scalar(tp, value, where)
    return value


_SCALAR_KINDS = {bool: ((bool,), "true or false"), int: ((numbers.Integral,), "an integer"),
                 float: ((numbers.Real,), "a number"), str: ((str,), "a string")}


def check_scalar(tp: Any, value: Any, where: str) -> None:
    """A one-line :class:`ConfigError` where a bool, int, float or str setting gets a value of another kind
    (``fall_height=abc``, ``num_envs=2.5``); None is left to the dataclass."""
    if tp not in _SCALAR_KINDS or value is None:
        return
    kinds, what = _SCALAR_KINDS[tp]
    if not isinstance(value, kinds) or (tp is not bool and isinstance(value, bool)):
        raise ConfigError(f"{where}: expected {what}, got {value!r}")


def from_dict(cls: type[T], data: dict[str, Any], where: str = "config") -> T:
    """Build dataclass ``cls`` from ``data``; an unknown key raises a one-line :class:`ConfigError`."""
    if not isinstance(data, dict):
        raise ConfigError(f"{where}: expected a mapping, got {type(data).__name__}")
    fields = {f.name: f for f in dataclasses.fields(cls)}  # type: ignore[arg-type]
    unknown = sorted(set(data) - set(fields))
    if unknown:
        raise ConfigError(f"{where}: unknown key {unknown[0]!r}; valid keys: {', '.join(sorted(fields))}")
    hints = typing.get_type_hints(cls)
    kwargs = {k: _convert(hints[k], v, f"{where}.{k}") for k, v in data.items()}
    try:
        return cls(**kwargs)
    except TypeError as exc:  # missing required keys
        raise ConfigError(f"{where}: {exc}") from exc


def override(obj: T, **changes: Any) -> T:
    """``dataclasses.replace`` with a one-line error for unknown field names."""
    names = {f.name for f in dataclasses.fields(obj)}  # type: ignore[arg-type]
    for key in changes:
        if key not in names:
            raise ConfigError(f"unknown key {key!r}; valid keys: {', '.join(sorted(names))}")
    return dataclasses.replace(obj, **changes)  # type: ignore[type-var]


def parse_overrides(items: list[str], flag: str) -> dict[str, Any]:
    """``["substeps=2", "cone=elliptic"]`` -> ``{"substeps": 2, "cone": "elliptic"}`` (values read as YAML)."""
    out: dict[str, Any] = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key:
            raise ConfigError(f"{flag} {item!r}: expected KEY=VALUE, e.g. substeps=2")
        try:
            out[key] = yaml.safe_load(value)
        except yaml.YAMLError as exc:
            raise ConfigError(f"{flag} {item!r}: the value is not valid YAML") from exc
    return out
