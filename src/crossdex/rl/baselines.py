"""The paper's methods and ablation knobs as env-config overrides (table: ``cfg/baselines.yaml``).

``method_overrides("mt_raw_a")`` -> ``{"action_mode": "raw", "obs_hand_dof": False, ...}``;
``env_overrides("crossdex", objective="vector", k=3, mount_randomization="off")`` merges a method with ablations;
``infer_method(settings)`` names the method a set of env settings (a checkpoint's, a result's) was trained with.
"""

from __future__ import annotations

import copy
import functools
from collections.abc import Mapping
from typing import Any

from crossdex.config import read_yaml
from crossdex.errors import ConfigError, UnknownNameError
from crossdex.paths import CFG_DIR

BASELINES_FILE = CFG_DIR / "baselines.yaml"
ENV_FILE = CFG_DIR / "env.yaml"


@functools.cache
def env_defaults() -> dict[str, Any]:
    """``cfg/env.yaml`` as read (the defaults every override applies to)."""
    return read_yaml(ENV_FILE)


def _knob_keys(knob: dict[str, Any]) -> set[str]:
    """The env keys one ablation knob writes."""
    return {knob["key"]} if "key" in knob else {k for over in knob["values"].values() for k in over}


@functools.cache
def _table() -> dict[str, Any]:
    data = read_yaml(BASELINES_FILE)
    where = "cfg/baselines.yaml"
    if set(data) != {"methods", "ablations"}:
        raise ConfigError(f"{where}: top-level keys must be methods and ablations, got {sorted(data)}")
    valid = set(env_defaults())
    for name, over in data["methods"].items():
        bad = sorted(set(over) - valid)
        if bad:
            raise ConfigError(f"{where}: method {name} sets unknown env key {bad[0]!r}; "
                              f"valid: {', '.join(sorted(valid))}")
    for name, knob in data["ablations"].items():
        if ("key" in knob) == ("values" in knob):
            raise ConfigError(f"{where}: ablation {name} needs either key + choices or values")
        bad = sorted(_knob_keys(knob) - valid)
        if bad:
            raise ConfigError(f"{where}: ablation {name} sets unknown env key {bad[0]!r}")
    return data


def method_names() -> list[str]:
    """The paper's methods, in table order (``crossdex`` first)."""
    return list(_table()["methods"])


def method_overrides(name: str) -> dict[str, Any]:
    """Env-config overrides of method ``name``; an unknown name raises :class:`UnknownNameError`."""
    methods = _table()["methods"]
    if name not in methods:
        raise UnknownNameError("method", name, methods)
    return copy.deepcopy(methods[name])


def ablation_names() -> list[str]:
    return list(_table()["ablations"])


def ablation_choices(name: str) -> list[str]:
    """Valid values of ablation ``name``, as strings (``k``: ``"1"``, ``"3"``, ...)."""
    knobs = _table()["ablations"]
    if name not in knobs:
        raise UnknownNameError("ablation", name, knobs)
    knob = knobs[name]
    return [str(c) for c in knob["choices"]] if "key" in knob else list(knob["values"])


def ablation_overrides(name: str, value: object) -> dict[str, Any]:
    """Env-config overrides of one ablation setting, e.g. ``("mount_randomization", "off")``."""
    choices = ablation_choices(name)
    text = ("on" if value else "off") if isinstance(value, bool) else str(value)
    if text not in choices:
        raise UnknownNameError(f"{name} value", text, choices)
    knob = _table()["ablations"][name]
    if "key" in knob:
        return {knob["key"]: knob["choices"][choices.index(text)]}
    return copy.deepcopy(knob["values"][text])


def env_overrides(method: str = "crossdex", **ablations: object) -> dict[str, Any]:
    """A method's overrides with ablation settings applied on top (unknown knobs and values raise)."""
    out = method_overrides(method)
    for name, value in ablations.items():
        out.update(ablation_overrides(name, value))
    return out


def _ablation_keys() -> set[str]:
    return {k for knob in _table()["ablations"].values() for k in _knob_keys(knob)}


def variant_keys() -> set[str]:
    """Every env key a method or an ablation sets (what tells two results' setups apart)."""
    return _ablation_keys() | {k for over in _table()["methods"].values() for k in over}


def full_settings(settings: Mapping[str, Any]) -> dict[str, Any]:
    """``settings`` on top of the cfg/env.yaml defaults."""
    return {**env_defaults(), **settings}


def infer_method(settings: Mapping[str, Any]) -> str | None:
    """The method whose overrides ``settings`` match, up to ablation knobs (None if none does).

    Keys no ablation controls (``action_mode``, ``obs_hand_dof``) must match exactly; among the candidates the
    one with the fewest differing ablation keys wins, ties going to the earlier method in the table.
    """
    full, free = full_settings(settings), _ablation_keys()
    best: tuple[int, str] | None = None
    for name, over in _table()["methods"].items():
        differ = {k for k, v in over.items() if full.get(k) != v}
        if differ <= free and (best is None or len(differ) < best[0]):
            best = (len(differ), name)
    return None if best is None else best[1]


def ablation_values(settings: Mapping[str, Any]) -> dict[str, str]:
    """The value of every ablation knob under ``settings`` (e.g. ``{"objective": "dexpilot", "k": "9", ...}``).

    A named value with overrides wins over one without (``{}``, "keep the default"), which is the fallback.
    """
    full, out = full_settings(settings), {}
    for name, knob in _table()["ablations"].items():
        if "key" in knob:
            out[name] = str(full.get(knob["key"]))
            continue
        matched = [v for v, over in knob["values"].items() if over and all(full.get(k) == x for k, x in over.items())]
        fallback = [v for v, over in knob["values"].items() if not over]
        out[name] = (matched or fallback or ["?"])[0]
    return out


def method_env_overrides(method: str | None = None, action_mode: str | None = None,
                         ablations: Mapping[str, object] | None = None) -> tuple[str, dict[str, Any]]:
    """(method, env overrides) of a run's ``--method``, ablation settings and ``--action-mode``: no method is
    ``crossdex``, or with the old ``action_mode="raw"`` MT-Raw-A (which contradicts an eigengrasp method)."""
    name = method or ("mt_raw_a" if action_mode == "raw" else "crossdex")
    if method and action_mode == "raw" and method_overrides(name)["action_mode"] != "raw":
        raise ConfigError(f"--action-mode raw contradicts --method {name} (eigengrasp actions); drop one")
    return name, env_overrides(name, **(ablations or {}))
